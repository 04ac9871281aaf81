handsplat_area_tests(train)
