handsplat_area_tests(cli)
