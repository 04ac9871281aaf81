handsplat_add_test(cl.runtime SOURCES test_runtime.cpp LIBS handsplat_cl LABELS "cl;device")
handsplat_add_test(cl.errors SOURCES test_errors.cpp LIBS handsplat_cl LABELS "cl;device")
handsplat_add_test(cl.cache SOURCES test_cache.cpp LIBS handsplat_cl LABELS "cl;device")
# The listing's shape on whatever the machine has: a first platform with a first device and its type,
# and the device the engine would choose (a GPU where there is one, so no particular type is assumed).
add_test(NAME cli.devices COMMAND handsplat_cli devices)
set_tests_properties(cli.devices PROPERTIES PASS_REGULAR_EXPRESSION "Platform 0: [^\n]+\n +Device 0:0: [^\n]+\n +type +[A-Z]+\n.*Selected: [0-9]+:[0-9]+ .+ \\[[A-Z]+\\]")
handsplat_oclgrind_test(cl.runtime "Runtime.*")
