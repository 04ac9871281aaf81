# fast_profile trains the bundled sample with the `fast` profile end to end (minutes): label slow.
handsplat_area_tests(train SLOW fast_profile)
