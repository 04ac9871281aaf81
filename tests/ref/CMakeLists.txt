handsplat_area_tests(ref)
