# view: `handsplat view`'s formats and path checks (no device), its HTTP server (view.server, Python),
# and the page in headless Chromium (view.browser, Node with playwright-core from viewer/node_modules).
# The last two serve cli.reconstruct_short's output (fixture short_run, written to tests/cli/short_run).
# They pose agents on the default device but carry no `device` label: the second platform's pass skips
# the short trainings that make their fixture.
handsplat_area_tests(view)

set(view_run "${PROJECT_BINARY_DIR}/tests/cli/short_run")
add_test(NAME view.server COMMAND /usr/bin/python3 "${CMAKE_CURRENT_SOURCE_DIR}/test_server.py")
set_tests_properties(view.server PROPERTIES LABELS view FIXTURES_REQUIRED short_run TIMEOUT 120
                     ENVIRONMENT "HANDSPLAT_BINARY=$<TARGET_FILE:handsplat_cli>;HANDSPLAT_VIEW_RUN=${view_run}")

# Exit 77 (skipped) without Chromium or the npm packages, or here without Node; a failure under CI=true.
find_program(HANDSPLAT_NODE node)
if(HANDSPLAT_NODE)
  set(browser_command ${HANDSPLAT_NODE} "${CMAKE_CURRENT_SOURCE_DIR}/test_viewer_browser.mjs")
else()
  set(browser_command /usr/bin/python3 -c "import os, sys; print('SKIPPED: node is missing (tools/setup.sh installs npm)'); sys.exit(1 if os.environ.get('CI') == 'true' else 77)")
endif()
add_test(NAME view.browser COMMAND ${browser_command})
set_tests_properties(view.browser PROPERTIES LABELS view FIXTURES_REQUIRED short_run SKIP_RETURN_CODE 77 TIMEOUT 180
                     ENVIRONMENT "HANDSPLAT_BINARY=$<TARGET_FILE:handsplat_cli>;HANDSPLAT_SOURCE_DIR=${PROJECT_SOURCE_DIR};HANDSPLAT_VIEW_RUN=${view_run};HANDSPLAT_WORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/browser")
