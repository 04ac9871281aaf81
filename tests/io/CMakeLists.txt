handsplat_area_tests(io)
