handsplat_area_tests(models)

# tools/convert_mano.py is Python (numpy, scipy from Debian); its test runs with the system interpreter.
if(EXISTS /usr/bin/python3)
  add_test(NAME models.convert_mano COMMAND /usr/bin/python3 "${CMAKE_CURRENT_SOURCE_DIR}/test_convert_mano.py")
  set_tests_properties(models.convert_mano PROPERTIES LABELS "models"
                       ENVIRONMENT "HANDSPLAT_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
endif()
