# ooc_prep: scene import and the out-of-core data preparation (seed Algorithms 1 and 2).
file(GLOB OOC_PREP_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp")
list(REMOVE_ITEM OOC_PREP_SOURCES "${CMAKE_CURRENT_SOURCE_DIR}/src/main.cpp")
add_library(ooc_prep STATIC ${OOC_PREP_SOURCES})
add_library(ooc::prep ALIAS ooc_prep)
target_include_directories(ooc_prep PUBLIC "${CMAKE_CURRENT_SOURCE_DIR}/include")
target_link_libraries(ooc_prep
  PUBLIC ooc::format glm::glm
  PRIVATE embree CGAL::CGAL TinyGLTF::TinyGLTF Threads::Threads ooc::warnings)

add_executable(ooc-prep src/main.cpp)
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
