# style.clang_format: the tracked C++ and OpenCL sources against .clang-format (clang_format_check.cmake).
# Without clang-format it exits 77 (skipped), and fails instead under CI=true, where tools/setup.sh has
# installed it. A few seconds: no label besides its area.
find_program(HANDSPLAT_CLANG_FORMAT NAMES clang-format clang-format-16 clang-format-15 clang-format-14)
if(HANDSPLAT_CLANG_FORMAT)
  set(format_command ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -DCLANG_FORMAT=${HANDSPLAT_CLANG_FORMAT}
      -P ${CMAKE_CURRENT_SOURCE_DIR}/clang_format_check.cmake)
else()
  set(format_command /bin/sh -c "echo 'SKIPPED: clang-format is missing (tools/setup.sh installs it)'; [ \"$CI\" = true ] && exit 1; exit 77")
endif()
add_test(NAME style.clang_format COMMAND ${format_command})
set_tests_properties(style.clang_format PROPERTIES LABELS style SKIP_RETURN_CODE 77)
