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
