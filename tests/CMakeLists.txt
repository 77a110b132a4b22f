# End-to-end tests of the two programs (exit codes, --help, the quick-start scene). The unit
# suites live beside their libraries (format/tests, prep/tests, shade/tests).
set(OOC_PREP_EXE $<TARGET_FILE:ooc-prep>)
set(OOC_SHADE_EXE $<TARGET_FILE:ooc-shade>)
add_test(NAME cli.prep_help COMMAND ooc-prep --help)
add_test(NAME cli.prep_version COMMAND ooc-prep --version)
set_tests_properties(cli.prep_version PROPERTIES PASS_REGULAR_EXPRESSION "ooc-prep ${PROJECT_VERSION}")
add_test(NAME cli.shade_help COMMAND ooc-shade --help)
add_test(NAME cli.shade_version COMMAND ooc-shade --version)
set_tests_properties(cli.shade_version PROPERTIES PASS_REGULAR_EXPRESSION "ooc-shade ${PROJECT_VERSION}")
add_test(NAME cli.prep_missing_input COMMAND ${CMAKE_COMMAND}
  -DEXE=$<TARGET_FILE:ooc-prep> -DEXPECT=2 "-DARGS=build;/nonexistent/scene.obj;-o;${CMAKE_CURRENT_BINARY_DIR}/x.ooc"
  -P "${CMAKE_CURRENT_SOURCE_DIR}/expect_exit.cmake")
add_test(NAME cli.prep_bad_flag COMMAND ${CMAKE_COMMAND}
  -DEXE=$<TARGET_FILE:ooc-prep> -DEXPECT=1 "-DARGS=build;--no-such-flag"
  -P "${CMAKE_CURRENT_SOURCE_DIR}/expect_exit.cmake")
