# End-to-end tests of the two programs (exit codes, --help, the quick-start scene). The unit
# suites live beside their libraries (format/tests, prep/tests, shade/tests).
set(OOC_PREP_EXE $<TARGET_FILE:ooc-prep>)
set(OOC_SHADE_EXE $<TARGET_FILE:ooc-shade>)
add_test(NAME cli.prep_help COMMAND ooc-prep --help)
add_test(NAME cli.prep_version COMMAND ooc-prep --version)
set_tests_properties(cli.prep_version PROPERTIES PASS_REGULAR_EXPRESSION "ooc-prep ${PROJECT_VERSION}")
add_test(NAME cli.shade_help COMMAND ooc-shade --help)
add_test(NAME cli.shade_version COMMAND ooc-shade --version)
set_tests_properties(cli.shade_version PROPERTIES PASS_REGULAR_EXPRESSION "ooc-shade ${PROJECT_VERSION}")
add_test(NAME cli.prep_missing_input COMMAND ${CMAKE_COMMAND}
  -DEXE=$<TARGET_FILE:ooc-prep> -DEXPECT=2 "-DARGS=build;/nonexistent/scene.obj;-o;${CMAKE_CURRENT_BINARY_DIR}/x.ooc"
  -P "${CMAKE_CURRENT_SOURCE_DIR}/expect_exit.cmake")
add_test(NAME cli.prep_bad_flag COMMAND ${CMAKE_COMMAND}
  -DEXE=$<TARGET_FILE:ooc-prep> -DEXPECT=1 "-DARGS=build;--no-such-flag"
  -P "${CMAKE_CURRENT_SOURCE_DIR}/expect_exit.cmake")

# End-to-end tests that run prep and shade together (tests/*_test.cpp): prep an archive, render
# it on the Vulkan device (lavapipe here), compare images.
file(GLOB OOC_E2E_TESTS CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp")
if(OOC_E2E_TESTS)
  add_executable(ooc_e2e_tests ${OOC_E2E_TESTS})
  target_link_libraries(ooc_e2e_tests PRIVATE ooc::prep ooc::shade GTest::gtest_main ooc::warnings)
  target_compile_definitions(ooc_e2e_tests PRIVATE
    OOC_SOURCE_DIR="${PROJECT_SOURCE_DIR}" OOC_SHARED_DIR="${PROJECT_SOURCE_DIR}/../shared"
    OOC_PREP_EXE="$<TARGET_FILE:ooc-prep>" OOC_SHADE_EXE="$<TARGET_FILE:ooc-shade>")
  add_dependencies(ooc_e2e_tests ooc-prep ooc-shade)
  gtest_discover_tests(ooc_e2e_tests DISCOVERY_TIMEOUT 60 PROPERTIES ENVIRONMENT "XDG_RUNTIME_DIR=/tmp")
endif()

# The shading service from the shell (examples/pipeline.sh: prep, serve, submit, poll, fetch, stop).
add_test(NAME example.pipeline COMMAND "${PROJECT_SOURCE_DIR}/examples/pipeline.sh" $<TARGET_FILE_DIR:ooc-prep>)
set_tests_properties(example.pipeline PROPERTIES ENVIRONMENT "XDG_RUNTIME_DIR=/tmp" TIMEOUT 120)

# The Vulkan tests once more with validation on (OOC_VALIDATION=1 enables
# VK_LAYER_KHRONOS_validation with synchronization validation; Debian: vulkan-validationlayers).
# Each entry fails on any error the layer prints ("vulkan validation error: ..." from
# VulkanContext's messenger, teardown messages included), and the render tests also assert the
# stats' validation_errors is 0 and validation_enabled is true. The reference-image renders
# (256x256) are left out for time: they run the same kernels as the 32x32 / 64x64 renders; the
# textured render (64x64) is in, for the kernels' textured variant and its extra binding.
# VulkanContextTest.ValidationLayerCountsErrors provokes errors on purpose and is left out.
find_file(OOC_VALIDATION_LAYER_JSON VkLayer_khronos_validation.json
  PATHS /usr/share/vulkan/explicit_layer.d /usr/local/share/vulkan/explicit_layer.d /etc/vulkan/explicit_layer.d
  NO_DEFAULT_PATH)
if(OOC_VALIDATION_LAYER_JSON)
  if(TARGET ooc_e2e_tests)
    add_test(NAME validation.e2e_render COMMAND ooc_e2e_tests
      "--gtest_filter=RenderTest.OutOfCore*:RenderTest.Budget*:RenderTest.Lightcuts*:TexturesTest.TexturedGltf*")
    set_tests_properties(validation.e2e_render PROPERTIES
      ENVIRONMENT "OOC_VALIDATION=1;XDG_RUNTIME_DIR=/tmp" FAIL_REGULAR_EXPRESSION "vulkan validation error" TIMEOUT 300)
  endif()
  if(TARGET ooc_shade_tests)
    add_test(NAME validation.shade COMMAND ooc_shade_tests "--gtest_filter=-VulkanContextTest.ValidationLayerCountsErrors")
    set_tests_properties(validation.shade PROPERTIES
      ENVIRONMENT "OOC_VALIDATION=1;XDG_RUNTIME_DIR=/tmp" FAIL_REGULAR_EXPRESSION "vulkan validation error" TIMEOUT 300)
  endif()
else()
  message(STATUS "VK_LAYER_KHRONOS_validation not found: the validation.* tests are not added (apt-get install vulkan-validationlayers)")
endif()

# The cluster drivers (cluster/): the Slurm job-array script against a stand-in sbatch, and the
# Ray driver on a local Ray cluster, skipped (exit 77) where Python has no `ray` module (Ray is
# optional: pip install ray). The Ray test starts Ray once for all its cases and keeps 2 workers
# busy, so CTest counts 2 processors for it.
add_test(NAME cluster.slurm_script COMMAND "${PROJECT_SOURCE_DIR}/cluster/tests/slurm_script_test.sh"
  $<TARGET_FILE:ooc-prep> $<TARGET_FILE:ooc-shade> "${PROJECT_SOURCE_DIR}")
set_tests_properties(cluster.slurm_script PROPERTIES ENVIRONMENT "XDG_RUNTIME_DIR=/tmp" TIMEOUT 120)
find_program(OOC_PYTHON3 NAMES python3)
if(OOC_PYTHON3)
  add_test(NAME cluster.ray_driver COMMAND "${OOC_PYTHON3}" "${PROJECT_SOURCE_DIR}/cluster/tests/ray_driver_test.py"
    --ooc-shade $<TARGET_FILE:ooc-shade> --ooc-prep $<TARGET_FILE:ooc-prep> --source "${PROJECT_SOURCE_DIR}")
  set_tests_properties(cluster.ray_driver PROPERTIES SKIP_RETURN_CODE 77 ENVIRONMENT "XDG_RUNTIME_DIR=/tmp"
    TIMEOUT 300 PROCESSORS 2)
endif()
