handsplat_area_tests(batch)
