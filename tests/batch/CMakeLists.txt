handsplat_area_tests(batch)

# tools/slurm/ on a single-node SLURM the test starts itself (slurm-wlm, munge, root: tools/setup.sh installs
# them); exit 77 (skipped) where SLURM cannot start, a failure under CI=true. Label `slurm`, not `device`: it
# trains on the default device only, like tools.fit_table.
add_test(NAME batch.slurm_array COMMAND /usr/bin/python3 "${CMAKE_CURRENT_SOURCE_DIR}/test_slurm_array.py")
set_tests_properties(batch.slurm_array PROPERTIES LABELS "batch;slurm" SKIP_RETURN_CODE 77 TIMEOUT 240
                     ENVIRONMENT "HANDSPLAT_SOURCE_DIR=${PROJECT_SOURCE_DIR};HANDSPLAT_BINARY=$<TARGET_FILE:handsplat_cli>")

# The executable: a bad manifest named by file, entry and field (and a non-zero exit), --list, an index
# out of range. None trains.
set(out "${CMAKE_CURRENT_BINARY_DIR}")
file(WRITE "${out}/bad_manifest.json" "{\"profile\": \"fast\", \"sequences\": [{\"name\": \"s\", \"path\": \"s\", \"config\": {\"single\": {\"iteratons\": 3}}}]}")
add_test(NAME batch.cli_bad_manifest COMMAND handsplat_cli batch ${out}/bad_manifest.json --out ${out}/bad_root)
set_tests_properties(batch.cli_bad_manifest PROPERTIES WILL_FAIL TRUE)
add_test(NAME batch.cli_bad_manifest_message COMMAND handsplat_cli batch ${out}/bad_manifest.json --out ${out}/bad_root)
set_tests_properties(batch.cli_bad_manifest_message PROPERTIES
                     PASS_REGULAR_EXPRESSION "bad_manifest.json: sequences\\[0\\] \\(\"s\"\\): field 'config': unknown field 'single.iteratons'")
file(WRITE "${out}/list_manifest.json" "{\"profile\": \"fast\", \"sequences\": [{\"name\": \"one\", \"path\": \"s1\"}, {\"path\": \"x/two\"}]}")
add_test(NAME batch.cli_list COMMAND handsplat_cli batch ${out}/list_manifest.json --out ${out}/list_root --list)
set_tests_properties(batch.cli_list PROPERTIES PASS_REGULAR_EXPRESSION "0\tone\tnew\n1\ttwo\tnew\n")
add_test(NAME batch.cli_index_out_of_range COMMAND handsplat_cli batch ${out}/list_manifest.json --out ${out}/list_root --index 2)
set_tests_properties(batch.cli_index_out_of_range PROPERTIES PASS_REGULAR_EXPRESSION "list_manifest.json: index 2 is out of range, the manifest has 2 sequences")
set_property(TEST batch.cli_bad_manifest batch.cli_bad_manifest_message batch.cli_list batch.cli_index_out_of_range
             APPEND PROPERTY LABELS batch)
