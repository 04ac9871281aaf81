# Python tools, run with Debian's /usr/bin/python3 (numpy, scipy).
add_test(NAME tools.convert_hold COMMAND /usr/bin/python3 "${CMAKE_CURRENT_SOURCE_DIR}/test_convert_hold.py")
set_tests_properties(tools.convert_hold PROPERTIES LABELS tools ENVIRONMENT "HANDSPLAT_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
