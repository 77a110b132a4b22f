# Warnings as an INTERFACE target that every project target links privately.
add_library(ooc_warnings INTERFACE)
add_library(ooc::warnings ALIAS ooc_warnings)
target_compile_options(ooc_warnings INTERFACE
  $<$<CXX_COMPILER_ID:GNU,Clang>:-Wall -Wextra -Wpedantic -Wshadow -Wno-missing-field-initializers>
  $<$<AND:$<BOOL:${OOC_WERROR}>,$<CXX_COMPILER_ID:GNU,Clang>>:-Werror>)
