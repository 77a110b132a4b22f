# Out-of-core many-lights renderer (Wang et al., TOG 2013).
cmake_minimum_required(VERSION 3.24)
project(ooc VERSION 0.1.0 DESCRIPTION "GPU-based out-of-core many-lights renderer" LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

option(OOC_BUILD_TESTS "Build the GoogleTest suites" ON)
option(OOC_BUILD_FUZZERS "Build the libFuzzer targets (needs clang)" ON)
# The sanitizers every fuzzer and its instrumented library copies run under, and the flags of
# both: ooc_fuzz_instrument for a library copy the fuzzers link, ooc_add_fuzzer for a target.
set(OOC_FUZZ_SANITIZERS address,undefined)
function(ooc_fuzz_instrument target)
  target_compile_options(${target} PRIVATE
    -fsanitize=fuzzer-no-link,${OOC_FUZZ_SANITIZERS} -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
endfunction()
function(ooc_add_fuzzer name)  # sources..., then link with target_link_libraries
  add_executable(${name} ${ARGN})
  target_compile_options(${name} PRIVATE
    -fsanitize=fuzzer,${OOC_FUZZ_SANITIZERS} -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer,${OOC_FUZZ_SANITIZERS})
endfunction()
option(OOC_WERROR "Treat warnings as errors" OFF)

list(APPEND CMAKE_MODULE_PATH "${CMAKE_CURRENT_SOURCE_DIR}/cmake")

# Every dependency comes from Debian 12's packages (scripts/install-deps.sh).
find_package(embree 3 CONFIG REQUIRED)
find_package(CGAL CONFIG REQUIRED)
find_package(OpenEXR CONFIG REQUIRED)
find_package(glm CONFIG REQUIRED)
find_package(Vulkan REQUIRED COMPONENTS glslangValidator)
find_package(nlohmann_json 3 CONFIG REQUIRED)
find_package(CLI11 CONFIG REQUIRED)
find_package(TinyGLTF CONFIG REQUIRED)
find_package(pugixml CONFIG REQUIRED)
find_package(Threads REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(XXHASH REQUIRED IMPORTED_TARGET libxxhash)
# stb_image (Debian's libstb, the decoder tinygltf links too): PNG and JPEG textures.
pkg_check_modules(STB REQUIRED IMPORTED_TARGET stb)

include(OocWarnings)
include(OocShaders)

if(OOC_BUILD_TESTS)
  find_package(GTest CONFIG REQUIRED)
  include(GoogleTest)
  enable_testing()
endif()

add_subdirectory(format)
add_subdirectory(prep)
add_subdirectory(shade)

option(OOC_BUILD_BENCH "Build the benchmark programs in bench/ (driven by bench/prep_bench.py)" ON)
if(OOC_BUILD_BENCH)
  add_subdirectory(bench)
endif()

if(OOC_BUILD_TESTS)
  add_subdirectory(tests)
  # The sources' formatting, with the clang-format Debian 12 ships (14): other versions format
  # some constructs differently, so the check would fail on code that version 14 accepts.
  find_program(CLANG_FORMAT NAMES clang-format-14 clang-format)
  if(CLANG_FORMAT)
    execute_process(COMMAND "${CLANG_FORMAT}" --version OUTPUT_VARIABLE clang_format_version)
    if(clang_format_version MATCHES "version 14\\.")
      add_test(NAME style.clang_format
               COMMAND ${CMAKE_COMMAND} -DCLANG_FORMAT=${CLANG_FORMAT} -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
                       -P ${PROJECT_SOURCE_DIR}/cmake/CheckFormat.cmake)
    else()
      message(STATUS "style.clang_format: skipped, ${CLANG_FORMAT} is not version 14")
    endif()
  endif()
endif()
