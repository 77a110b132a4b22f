# ooc_add_shaders(TARGET target SOURCES a.comp b.comp INCLUDE_DIRS dir... [OPTIMIZE regex])
# Compiles each GLSL compute shader to SPIR-V with glslangValidator at build time and embeds
# the words in a generated C++ source (one `std::span<const uint32_t>` per shader), so the
# binaries carry their pipelines and never look for files at run time. Shaders whose name
# matches OPTIMIZE are compiled with glslang's SPIR-V optimizer (-Os): the driver then has less
# to lower when it creates the pipeline (shade/CMakeLists.txt says which, and why not all).
function(ooc_add_shaders)
  cmake_parse_arguments(ARG "" "TARGET;NAMESPACE;OPTIMIZE" "SOURCES;INCLUDE_DIRS;DEPENDS" ${ARGN})
  set(outdir "${CMAKE_CURRENT_BINARY_DIR}/spirv")
  file(MAKE_DIRECTORY "${outdir}")
  set(include_flags)
  foreach(dir IN LISTS ARG_INCLUDE_DIRS)
    list(APPEND include_flags "-I${dir}")
  endforeach()
  set(spv_files)
  set(names)
  foreach(src IN LISTS ARG_SOURCES)
    get_filename_component(name "${src}" NAME_WE)
    get_filename_component(abs "${src}" ABSOLUTE)
    set(spv "${outdir}/${name}.spv")
    set(opt)
    if(ARG_OPTIMIZE AND name MATCHES "${ARG_OPTIMIZE}")
      set(opt -Os)
    endif()
    add_custom_command(
      OUTPUT "${spv}"
      COMMAND Vulkan::glslangValidator --target-env vulkan1.2 -V ${opt} ${include_flags} -o "${spv}" "${abs}"
      DEPENDS "${abs}" ${ARG_DEPENDS}
      COMMENT "glslangValidator ${name}.comp"
      VERBATIM)
    list(APPEND spv_files "${spv}")
    list(APPEND names "${name}")
  endforeach()
  set(gen "${CMAKE_CURRENT_BINARY_DIR}/${ARG_TARGET}_spirv.cpp")
  add_custom_command(
    OUTPUT "${gen}"
    COMMAND ${CMAKE_COMMAND} -DOUT=${gen} -DNAMESPACE=${ARG_NAMESPACE} "-DNAMES=${names}" "-DFILES=${spv_files}"
            -P "${PROJECT_SOURCE_DIR}/cmake/EmbedSpirv.cmake"
    DEPENDS ${spv_files} "${PROJECT_SOURCE_DIR}/cmake/EmbedSpirv.cmake"
    COMMENT "Embedding SPIR-V for ${ARG_TARGET}"
    VERBATIM)
  target_sources(${ARG_TARGET} PRIVATE "${gen}")
endfunction()
