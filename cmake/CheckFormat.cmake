# The CTest `style.clang_format`: every C++ source of the product, its tests and benchmarks is
# formatted as .clang-format says (scripts/format.sh fixes it).
#   cmake -DCLANG_FORMAT=PATH -DSOURCE_DIR=DIR -P CheckFormat.cmake
set(dirs format prep shade tests bench)
set(files)
foreach(dir IN LISTS dirs)
  file(GLOB_RECURSE found "${SOURCE_DIR}/${dir}/*.cpp" "${SOURCE_DIR}/${dir}/*.h")
  list(APPEND files ${found})
endforeach()
list(SORT files)
execute_process(COMMAND "${CLANG_FORMAT}" --style=file --dry-run --Werror ${files}
                WORKING_DIRECTORY "${SOURCE_DIR}" RESULT_VARIABLE rc ERROR_VARIABLE out)
if(NOT rc EQUAL 0)
  string(REGEX MATCHALL "[^\n]*error:[^\n]*" lines "${out}")
  list(LENGTH lines n)
  list(SUBLIST lines 0 20 first)
  list(JOIN first "\n" shown)
  message(FATAL_ERROR "${n} places are not formatted as .clang-format says; run scripts/format.sh\n${shown}")
endif()
