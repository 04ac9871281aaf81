# Runs `EXE selftest --quick [--inject-error INJECT]` and fails unless the exit code is EXPECT_RC
# and the output matches the regular expression EXPECT (a CTest PASS_REGULAR_EXPRESSION alone would
# ignore the exit code).
set(args selftest --quick)
if(INJECT)
  list(APPEND args --inject-error ${INJECT})
endif()
execute_process(COMMAND ${EXE} ${args} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
message("${out}${err}")
if(NOT rc EQUAL EXPECT_RC)
  message(FATAL_ERROR "handsplat ${args}: exit code ${rc}, expected ${EXPECT_RC}")
endif()
if(NOT out MATCHES "${EXPECT}")
  message(FATAL_ERROR "handsplat ${args}: the output does not match '${EXPECT}'")
endif()
