handsplat_area_tests(models)

# tools/convert_mano.py is Python (numpy, scipy from Debian); its test runs with the system interpreter:
# exit 77 (skipped) without it, a failure under CI=true.
if(EXISTS /usr/bin/python3)
  set(convert_mano_command /usr/bin/python3 "${CMAKE_CURRENT_SOURCE_DIR}/test_convert_mano.py")
else()
  set(convert_mano_command /bin/sh -c "echo 'SKIPPED: no /usr/bin/python3 (tools/setup.sh installs it)'; [ \"$CI\" = true ] && exit 1; exit 77")
endif()
add_test(NAME models.convert_mano COMMAND ${convert_mano_command})
set_tests_properties(models.convert_mano PROPERTIES LABELS "models" SKIP_RETURN_CODE 77
                     ENVIRONMENT "HANDSPLAT_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
