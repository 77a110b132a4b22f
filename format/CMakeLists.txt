# ooc_format: the on-disk layout, its readers and writers, and the GPU-side struct layouts.
# Links neither Embree nor Vulkan: a reader who opens format/ learns the whole archive.
configure_file(include/ooc/format/version.h.in "${CMAKE_CURRENT_BINARY_DIR}/include/ooc/format/version.h" @ONLY)

file(GLOB OOC_FORMAT_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp")
add_library(ooc_format STATIC ${OOC_FORMAT_SOURCES})
add_library(ooc::format ALIAS ooc_format)
target_include_directories(ooc_format PUBLIC
  "${CMAKE_CURRENT_SOURCE_DIR}/include" "${CMAKE_CURRENT_BINARY_DIR}/include")
target_link_libraries(ooc_format PUBLIC nlohmann_json::nlohmann_json PRIVATE PkgConfig::XXHASH ooc::warnings)
set_target_properties(ooc_format PROPERTIES POSITION_INDEPENDENT_CODE ON)

if(OOC_BUILD_TESTS)
  file(GLOB OOC_FORMAT_TESTS CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/tests/*_test.cpp")
  add_executable(ooc_format_tests ${OOC_FORMAT_TESTS})
  target_link_libraries(ooc_format_tests PRIVATE ooc::format GTest::gtest_main ooc::warnings)
  target_compile_definitions(ooc_format_tests PRIVATE
    OOC_SOURCE_DIR="${PROJECT_SOURCE_DIR}" OOC_SHARED_DIR="${PROJECT_SOURCE_DIR}/../shared")
  gtest_discover_tests(ooc_format_tests DISCOVERY_TIMEOUT 60)
endif()

# libFuzzer targets for the archive and graph readers, built when the compiler is clang
# (configure with CC=clang CXX=clang++; see CONTRIBUTING.md). The format sources are compiled
# again, instrumented (coverage + ASan + UBSan), into ooc_format_fuzz, which every fuzzer links:
# instrumenting only the fuzzer's own file would leave the readers blind to libFuzzer and the
# sanitizers. That copy defines FUZZING_BUILD_MODE_UNSAFE_FOR_PRODUCTION, which skips checksum
# comparisons so mutations reach the checks behind them; nothing else links it.
if(OOC_BUILD_FUZZERS AND CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  add_library(ooc_format_fuzz STATIC ${OOC_FORMAT_SOURCES})
  target_include_directories(ooc_format_fuzz PUBLIC
    "${CMAKE_CURRENT_SOURCE_DIR}/include" "${CMAKE_CURRENT_BINARY_DIR}/include")
  target_compile_definitions(ooc_format_fuzz PUBLIC FUZZING_BUILD_MODE_UNSAFE_FOR_PRODUCTION)
  ooc_fuzz_instrument(ooc_format_fuzz)
  target_link_libraries(ooc_format_fuzz PUBLIC nlohmann_json::nlohmann_json PkgConfig::XXHASH PRIVATE ooc::warnings)
  file(GLOB OOC_FORMAT_FUZZERS CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/fuzz/*_fuzzer.cpp")
  foreach(src IN LISTS OOC_FORMAT_FUZZERS)
    get_filename_component(name "${src}" NAME_WE)
    ooc_add_fuzzer(${name} "${src}")
    target_link_libraries(${name} PRIVATE ooc_format_fuzz ooc::warnings)
  endforeach()
endif()
