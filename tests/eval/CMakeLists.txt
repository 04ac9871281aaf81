handsplat_area_tests(eval)
