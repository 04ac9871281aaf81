handsplat_area_tests(cli)

# End-to-end checks of the executable: a render of the bundled scene, its gradient PLY, and bad
# input failing with a message that names the file and the field.
set(scene "${PROJECT_SOURCE_DIR}/data/scenes/sample.ply")
set(camera "${PROJECT_SOURCE_DIR}/data/scenes/sample_camera.json")
set(out "${CMAKE_CURRENT_BINARY_DIR}")
add_test(NAME cli.render COMMAND handsplat_cli render ${scene} --camera ${camera} --out ${out}/render.exr --png ${out}/render.png)
set_tests_properties(cli.render PROPERTIES PASS_REGULAR_EXPRESSION "rendered 18000 Gaussians" FIXTURES_SETUP rendered)
add_test(NAME cli.render_gradients COMMAND handsplat_cli render ${scene} --camera ${camera} --out ${out}/render2.exr
         --grad-weights ${out}/render.exr --grad-out ${out}/grads.ply)
set_tests_properties(cli.render_gradients PROPERTIES PASS_REGULAR_EXPRESSION "wrote dL/d\\(stored properties\\)" FIXTURES_REQUIRED rendered)
file(WRITE "${out}/bad_camera.json" "{\"width\": 0, \"height\": 10}")
add_test(NAME cli.render_bad_camera COMMAND handsplat_cli render ${scene} --camera ${out}/bad_camera.json --out ${out}/x.exr)
set_tests_properties(cli.render_bad_camera PROPERTIES WILL_FAIL TRUE)
add_test(NAME cli.render_bad_camera_message COMMAND handsplat_cli render ${scene} --camera ${out}/bad_camera.json --out ${out}/x.exr)
set_tests_properties(cli.render_bad_camera_message PROPERTIES PASS_REGULAR_EXPRESSION "bad_camera.json: field 'width' is 0")

# `handsplat reconstruct`: the effective configuration, a bad configuration named by file and field,
# and a short run of the bundled sample (8 frames at half size, a few iterations) through the
# executable, with the exit code and the summary line it prints.
add_test(NAME cli.reconstruct_print_config COMMAND handsplat_cli reconstruct --profile fast --print-config)
set_tests_properties(cli.reconstruct_print_config PROPERTIES PASS_REGULAR_EXPRESSION "\"profile\": \"fast\"")
file(WRITE "${out}/bad_train.json" "{\"profile\": \"fast\", \"single\": {\"iterations\": -4}}")
add_test(NAME cli.reconstruct_bad_config COMMAND handsplat_cli reconstruct ${PROJECT_SOURCE_DIR}/data/sample
         --config ${out}/bad_train.json --out ${out}/bad_run)
set_tests_properties(cli.reconstruct_bad_config PROPERTIES PASS_REGULAR_EXPRESSION "bad_train.json: invalid configuration:.*'single.iterations' is -4")
file(WRITE "${out}/short_train.json" "{\"profile\": \"fast\", \"frames\": {\"count\": 8, \"downscale\": 2},
  \"agents\": {\"hand_gaussians\": 512, \"object_gaussians\": 512, \"triplane_resolution\": 16},
  \"single\": {\"iterations\": 6}, \"joint\": {\"iterations\": 3}, \"output\": {\"video\": false}}")
add_test(NAME cli.reconstruct_short COMMAND handsplat_cli reconstruct ${PROJECT_SOURCE_DIR}/data/sample
         --config ${out}/short_train.json --out ${out}/short_run --models ${PROJECT_SOURCE_DIR}/data/models)
set_tests_properties(cli.reconstruct_short PROPERTIES PASS_REGULAR_EXPRESSION "PSNR in the masks: initial .* joint .* dB.*Look at it in the browser: handsplat view .*short_run"
                     FIXTURES_SETUP short_run)  # view.server and view.browser serve its output

# Every check above runs the executable on the chosen OpenCL device.
set_property(TEST cli.render cli.render_gradients cli.render_bad_camera cli.render_bad_camera_message
             cli.reconstruct_print_config cli.reconstruct_bad_config cli.reconstruct_short APPEND PROPERTY LABELS cli device)

# `handsplat selftest --quick` on the chosen device: exit 0 with every row of the table passing; and
# a wrong value (one device value perturbed by the hidden --inject-error) gives exit 1, that row
# marked NO and the failure counted (selftest_check.cmake checks exit code and output together).
set(selftest_check "${CMAKE_CURRENT_SOURCE_DIR}/selftest_check.cmake")
add_test(NAME cli.selftest COMMAND ${CMAKE_COMMAND} -DEXE=$<TARGET_FILE:handsplat_cli> -DEXPECT_RC=0
         "-DEXPECT=raster\\.forward .* yes .*raster\\.backward .* yes .*optim\\.adam .* yes .*all 8 checks passed"
         -P ${selftest_check})
add_test(NAME cli.selftest_detects_error COMMAND ${CMAKE_COMMAND} -DEXE=$<TARGET_FILE:handsplat_cli> -DEXPECT_RC=1
         -DINJECT=raster.backward "-DEXPECT=raster\\.backward .* NO .*FAILED: 1 of 8 checks" -P ${selftest_check})
set_property(TEST cli.selftest cli.selftest_detects_error APPEND PROPERTY LABELS cli device)
