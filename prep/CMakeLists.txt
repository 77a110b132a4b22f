# ooc-prep: scene import and the out-of-core data preparation (the paper's Algorithms 1 and 2).
# One static library per folder of src/, in pipeline order, each linking only what it needs:
#
#   import    OBJ / PLY / glTF / Mitsuba XML into a Scene (triangles, materials, textures, emitters,
#             camera); the texture store (stb_image decoding, the albedo lookup); the scene
#             analysis that decides which effects shade simulates.
#   geometry  Morton sort, geometry chunks, their SBVHs (Embree) and the top-level HLBVH.
#   lights    VPL generation, light chunks and their light trees.
#   view      per view: primary visibility (surface samples), the sample tree, shafts,
#             PARTITIONMATRIX and PACKCHUNKINTOBLOCK (light and mesh blocks), camera paths.
#   build     the pipelines of `ooc-prep build` and `ooc-prep view`: the archive, the
#             manifest, the graph files.
#   cmd       the ooc-prep program.
set(OOC_PREP_INCLUDE "${CMAKE_CURRENT_SOURCE_DIR}/include")

function(ooc_prep_library name folder)
  file(GLOB sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/src/${folder}/*.cpp")
  add_library(${name} STATIC ${sources})
  target_include_directories(${name} PUBLIC "${OOC_PREP_INCLUDE}")
  target_link_libraries(${name} PRIVATE ooc::warnings)
endfunction()

ooc_prep_library(ooc_prep_import import)
target_link_libraries(ooc_prep_import PUBLIC ooc::format glm::glm PRIVATE TinyGLTF::TinyGLTF pugixml::pugixml PkgConfig::STB)

ooc_prep_library(ooc_prep_geometry geometry)
target_link_libraries(ooc_prep_geometry PUBLIC ooc_prep_import embree PRIVATE Threads::Threads)

ooc_prep_library(ooc_prep_lights lights)
target_link_libraries(ooc_prep_lights PUBLIC ooc_prep_geometry PRIVATE Threads::Threads)

ooc_prep_library(ooc_prep_view view)
target_link_libraries(ooc_prep_view PUBLIC ooc_prep_lights PRIVATE CGAL::CGAL Threads::Threads)

ooc_prep_library(ooc_prep_build build)
target_link_libraries(ooc_prep_build PUBLIC ooc_prep_view)

# ooc::prep: everything the program, the tests and the benchmarks link.
add_library(ooc_prep INTERFACE)
add_library(ooc::prep ALIAS ooc_prep)
target_link_libraries(ooc_prep INTERFACE ooc_prep_build)

add_executable(ooc-prep src/cmd/main.cpp)
target_link_libraries(ooc-prep PRIVATE ooc::prep CLI11::CLI11 ooc::warnings)
# The programs sit at the top of the build tree (build/ooc-prep), where the scripts expect them.
set_target_properties(ooc-prep PROPERTIES RUNTIME_OUTPUT_DIRECTORY "${PROJECT_BINARY_DIR}")

if(OOC_BUILD_TESTS)
  file(GLOB OOC_PREP_TESTS CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/tests/*_test.cpp")
  add_executable(ooc_prep_tests ${OOC_PREP_TESTS})
  target_link_libraries(ooc_prep_tests PRIVATE ooc::prep embree GTest::gtest_main ooc::warnings)
  target_compile_definitions(ooc_prep_tests PRIVATE
    OOC_SOURCE_DIR="${PROJECT_SOURCE_DIR}" OOC_SHARED_DIR="${PROJECT_SOURCE_DIR}/../shared")
  gtest_discover_tests(ooc_prep_tests DISCOVERY_TIMEOUT 60)
endif()

# libFuzzer targets for the importers (OBJ, PLY, glTF, GLB), built like format's (clang only;
# CONTRIBUTING.md): the import sources are compiled again, instrumented, into
# ooc_prep_import_fuzz over format's instrumented copy, so coverage reaches every parser.
if(OOC_BUILD_FUZZERS AND CMAKE_CXX_COMPILER_ID STREQUAL "Clang" AND TARGET ooc_format_fuzz)
  file(GLOB OOC_PREP_IMPORT_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/src/import/*.cpp")
  add_library(ooc_prep_import_fuzz STATIC ${OOC_PREP_IMPORT_SOURCES})
  target_include_directories(ooc_prep_import_fuzz PUBLIC "${OOC_PREP_INCLUDE}")
  ooc_fuzz_instrument(ooc_prep_import_fuzz)
  target_link_libraries(ooc_prep_import_fuzz PUBLIC ooc_format_fuzz glm::glm PRIVATE TinyGLTF::TinyGLTF pugixml::pugixml PkgConfig::STB ooc::warnings)
  file(GLOB OOC_PREP_FUZZERS CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/fuzz/*_fuzzer.cpp")
  foreach(src IN LISTS OOC_PREP_FUZZERS)
    get_filename_component(name "${src}" NAME_WE)
    ooc_add_fuzzer(${name} "${src}")
    target_link_libraries(${name} PRIVATE ooc_prep_import_fuzz ooc::warnings)
  endforeach()
endif()
