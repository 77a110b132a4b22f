# ooc_shade: Vulkan compute shading through the out-of-core scheduler (seed Algorithms 3-6).
file(GLOB OOC_SHADE_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp")
list(REMOVE_ITEM OOC_SHADE_SOURCES "${CMAKE_CURRENT_SOURCE_DIR}/src/main.cpp")
file(GLOB OOC_SHADE_SHADERS CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/shaders/*.comp")
file(GLOB OOC_SHADE_SHADER_INCLUDES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/shaders/*.glsl")

find_package(PNG REQUIRED)  # libpng (libpng-dev) for the --png preview

add_library(ooc_shade STATIC ${OOC_SHADE_SOURCES})
add_library(ooc::shade ALIAS ooc_shade)
target_include_directories(ooc_shade PUBLIC "${CMAKE_CURRENT_SOURCE_DIR}/include")
target_link_libraries(ooc_shade
  PUBLIC ooc::format
  PRIVATE Vulkan::Vulkan OpenEXR::OpenEXR PNG::PNG glm::glm Threads::Threads ooc::warnings)
if(OOC_SHADE_SHADERS)
  ooc_add_shaders(TARGET ooc_shade NAMESPACE shaders SOURCES ${OOC_SHADE_SHADERS}
    INCLUDE_DIRS "${PROJECT_SOURCE_DIR}/format/include" "${CMAKE_CURRENT_SOURCE_DIR}/shaders"
    DEPENDS ${OOC_SHADE_SHADER_INCLUDES} "${PROJECT_SOURCE_DIR}/format/include/ooc/format/layout.h")
endif()

add_executable(ooc-shade src/main.cpp)
target_link_libraries(ooc-shade PRIVATE ooc::shade CLI11::CLI11 ooc::warnings)
set_target_properties(ooc-shade PROPERTIES RUNTIME_OUTPUT_DIRECTORY "${PROJECT_BINARY_DIR}")

if(OOC_BUILD_TESTS)
  file(GLOB OOC_SHADE_TESTS CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/tests/*_test.cpp")
  if(OOC_SHADE_TESTS)
    add_executable(ooc_shade_tests ${OOC_SHADE_TESTS})
    target_link_libraries(ooc_shade_tests PRIVATE ooc::shade Vulkan::Vulkan OpenEXR::OpenEXR PNG::PNG GTest::gtest_main ooc::warnings)
    target_compile_definitions(ooc_shade_tests PRIVATE
      OOC_SOURCE_DIR="${PROJECT_SOURCE_DIR}" OOC_SHARED_DIR="${PROJECT_SOURCE_DIR}/../shared")
    gtest_discover_tests(ooc_shade_tests DISCOVERY_TIMEOUT 60 PROPERTIES ENVIRONMENT "XDG_RUNTIME_DIR=/tmp")
  endif()
endif()
