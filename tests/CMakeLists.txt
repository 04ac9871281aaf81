# One executable per operation; CTest names are dotted by area (`raster.forward`), so
# `ctest -R raster.` runs a group. Tests that take over ~20 s carry the label `slow`.
function(handsplat_add_test name)
  cmake_parse_arguments(T "" "" "SOURCES;LIBS;LABELS" ${ARGN})
  string(REPLACE "." "_" exe "test_${name}")
  add_executable(${exe} ${T_SOURCES})
  target_include_directories(${exe} PRIVATE "${PROJECT_SOURCE_DIR}/tests")
  target_link_libraries(${exe} PRIVATE ${T_LIBS} GTest::gtest GTest::gtest_main handsplat_warnings)
  add_test(NAME ${name} COMMAND ${exe})
  set_tests_properties(${name} PROPERTIES LABELS "${T_LABELS}" ENVIRONMENT "HANDSPLAT_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
endfunction()

# handsplat_area_tests(<area>): every tests/<area>/test_<name>.cpp becomes the CTest `<area>.<name>`,
# linked against the whole library. A file name listed in SLOW gets the `slow` label.
function(handsplat_area_tests area)
  cmake_parse_arguments(A "" "" "SLOW" ${ARGN})
  file(GLOB tests CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp")
  foreach(t IN LISTS tests)
    get_filename_component(stem "${t}" NAME_WE)
    string(REGEX REPLACE "^test_" "" name "${stem}")
    set(labels "${area}")
    if(name IN_LIST A_SLOW)
      list(APPEND labels slow)
    endif()
    handsplat_add_test(${area}.${name} SOURCES "${t}" LIBS handsplat LABELS "${labels}")
  endforeach()
endfunction()

foreach(area IN ITEMS cl ref io models ops eval train cli tools)
  if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/${area}/CMakeLists.txt")
    add_subdirectory(${area})
  endif()
endforeach()
