# Benchmarks (not tests): bench/prep_bench.py drives ooc-prep and embree_commit_bench.
add_executable(embree_commit_bench embree_commit_bench.cpp)
target_link_libraries(embree_commit_bench PRIVATE ooc::prep embree nlohmann_json::nlohmann_json ooc::warnings)
# Beside the programs at the top of the build tree, where prep_bench.py looks for it.
set_target_properties(embree_commit_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY "${PROJECT_BINARY_DIR}")
# CONSTRUCTSBVH alone on a scene's chunks (time, references, SAH cost): for profiling the build.
add_executable(sbvh_chunk_bench sbvh_chunk_bench.cpp)
target_link_libraries(sbvh_chunk_bench PRIVATE ooc::prep embree nlohmann_json::nlohmann_json ooc::warnings)
set_target_properties(sbvh_chunk_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY "${PROJECT_BINARY_DIR}")

# The shadow-ray benchmark of bench/shade_speed_bench.py: the product's visibility kernel (the
# texel-buffer test kernel, built with the tests) against Embree on the same segments.
if(TARGET ooc_shade_test_kernels)
  add_executable(shadow_ray_bench shadow_ray_bench.cpp)
  target_include_directories(shadow_ray_bench PRIVATE "${PROJECT_SOURCE_DIR}/shade/shaders/common")
  target_link_libraries(shadow_ray_bench PRIVATE ooc_shade_shading ooc_shade_test_kernels embree
                        nlohmann_json::nlohmann_json Threads::Threads ooc::warnings)
  set_target_properties(shadow_ray_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY "${PROJECT_BINARY_DIR}")
endif()

# The daemon's HTTP layer against libmicrohttpd (bench/http_server_bench.cpp), where
# libmicrohttpd-dev is installed: a bench-only dependency, the product does not use it.
pkg_check_modules(MHD QUIET IMPORTED_TARGET libmicrohttpd)
if(MHD_FOUND)
  add_executable(http_server_bench http_server_bench.cpp)
  target_link_libraries(http_server_bench PRIVATE ooc_shade_service PkgConfig::MHD nlohmann_json::nlohmann_json
                        Threads::Threads ooc::warnings)
  set_target_properties(http_server_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY "${PROJECT_BINARY_DIR}")
endif()

# The clamp compensation's spread, host loop against CLAMPCOMPENSATION, side by side on
# synthetic frames (bench/clamp_compensation_bench.cpp; docs/accuracy.md section C).
if(TARGET ooc_shade_tests)
  add_executable(clamp_compensation_bench clamp_compensation_bench.cpp)
  target_include_directories(clamp_compensation_bench PRIVATE "${PROJECT_SOURCE_DIR}/shade/shaders/common"
                             "${PROJECT_SOURCE_DIR}/shade/src/render" "${PROJECT_SOURCE_DIR}/shade/tests")
  target_link_libraries(clamp_compensation_bench PRIVATE ooc::shade ooc::warnings)
  set_target_properties(clamp_compensation_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY "${PROJECT_BINARY_DIR}")
endif()
