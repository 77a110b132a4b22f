# Benchmarks (not tests): bench/prep_bench.py drives ooc-prep and embree_commit_bench.
add_executable(embree_commit_bench embree_commit_bench.cpp)
target_link_libraries(embree_commit_bench PRIVATE ooc::prep embree nlohmann_json::nlohmann_json ooc::warnings)
# Beside the programs at the top of the build tree, where prep_bench.py looks for it.
set_target_properties(embree_commit_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY "${PROJECT_BINARY_DIR}")
