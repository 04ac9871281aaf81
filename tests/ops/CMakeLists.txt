handsplat_area_tests(ops)
