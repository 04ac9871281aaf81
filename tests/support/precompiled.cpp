// The translation unit that builds the suites' shared precompiled header (handsplat_test_pch in
// tests/CMakeLists.txt); every test executable reuses it.
