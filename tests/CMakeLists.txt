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
