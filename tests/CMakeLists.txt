# One executable per operation; CTest names are dotted by area (`raster.forward`), so
# `ctest -R raster.` runs a group. Tests that take over ~20 s carry the label `slow`.

# The headers nearly every suite parses (GoogleTest, Eigen, fmt, the standard library's), precompiled
# once with the suites' flags and reused by every test executable: 4.9 -> 2.5 s for ops.loss_contact's
# file, 8.9 -> 7.1 s for train.joint_penetration's, about a minute of the test command's build on two
# cores. A suite whose flags or definitions differ gets no use of it from GCC and parses the headers
# itself, so nothing depends on it but build time.
add_library(handsplat_test_pch OBJECT support/precompiled.cpp)
target_link_libraries(handsplat_test_pch PRIVATE GTest::gtest Eigen3::Eigen fmt::fmt handsplat_warnings)
target_precompile_headers(handsplat_test_pch PRIVATE <gtest/gtest.h> <Eigen/Core> <fmt/format.h> <filesystem> <string>
                          <vector>)
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  target_compile_options(handsplat_test_pch PRIVATE -O1)
endif()
function(handsplat_add_test name)
  cmake_parse_arguments(T "" "" "SOURCES;LIBS;LABELS" ${ARGN})
  string(REPLACE "." "_" exe "test_${name}")
  add_executable(${exe} ${T_SOURCES})
  target_include_directories(${exe} PRIVATE "${PROJECT_SOURCE_DIR}/tests")
  target_link_libraries(${exe} PRIVATE ${T_LIBS} GTest::gtest GTest::gtest_main handsplat_warnings)
  target_precompile_headers(${exe} REUSE_FROM handsplat_test_pch)
  # The suites' own code is set-up and comparisons around the libraries (built with the project's
  # flags): -O1 compiles a test's GoogleTest and Eigen templates 20-25 % faster than -O3 (measured on
  # ops.loss_penetration and train.joint_penetration), and the whole test command has to fit CI's 15
  # minutes on two cores, most of which is building.
  if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
    target_compile_options(${exe} PRIVATE -O1)
  endif()
  add_test(NAME ${name} COMMAND ${exe})
  set_tests_properties(${name} PROPERTIES LABELS "${T_LABELS}" ENVIRONMENT "HANDSPLAT_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
endfunction()

# Tests of these areas open an OpenCL device and carry the label `device` besides their area:
# tools/quickstart runs `ctest -L device` once more on every other platform it finds.
set(HANDSPLAT_DEVICE_AREAS cl cli ops train batch)

# handsplat_area_tests(<area>): every tests/<area>/test_<name>.cpp becomes the CTest `<area>.<name>`,
# linked against its own layer, handsplat_<area> (which brings the layers below it), and the references
# (handsplat_ref, the tests' oracle), nothing else: a test that includes a header of a layer above its
# own fails to build (host/CMakeLists.txt has the order). A file name listed in SLOW gets the `slow` label
# and a high COST, so that `ctest -j` starts it first even without cost data (a fresh build folder, as
# in CI): it is the suite's longest test, and started after the others it alone sets the suite's end.
function(handsplat_area_tests area)
  cmake_parse_arguments(A "" "" "SLOW" ${ARGN})
  file(GLOB tests CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp")
  foreach(t IN LISTS tests)
    get_filename_component(stem "${t}" NAME_WE)
    string(REGEX REPLACE "^test_" "" name "${stem}")
    set(labels "${area}")
    if(area IN_LIST HANDSPLAT_DEVICE_AREAS)
      list(APPEND labels device)
    endif()
    if(name IN_LIST A_SLOW)
      list(APPEND labels slow)
    endif()
    handsplat_add_test(${area}.${name} SOURCES "${t}" LIBS handsplat_${area} handsplat_ref LABELS "${labels}")
    if(name IN_LIST A_SLOW)
      set_tests_properties(${area}.${name} PROPERTIES COST 10000)
    endif()
  endforeach()
endfunction()

# handsplat_oclgrind_test(<area>.<name> <gtest filter> [CHECKS <flag>...]): the small cases of the
# kernel test `<area>.<name>` once more under Oclgrind (CTest `oclgrind.<area>.<name>`, label
# `oclgrind`), failing on any error or warning it reports (tests/support/oclgrind_check.cmake).
# CHECKS defaults to every checker: --data-races --uninitialized --check-api; a test that needs
# fewer says why next to its call. Only when oclgrind is installed (tools/setup.sh installs it);
# Oclgrind interprets every instruction, so each filter keeps to cases that take seconds there.
find_program(HANDSPLAT_OCLGRIND oclgrind)
# Without oclgrind the pass is one skipped test (exit 77) saying so, and a failure under CI=true, where
# tools/setup.sh has installed it: a missing pass must not look like a passing one there.
if(NOT HANDSPLAT_OCLGRIND)
  add_test(NAME oclgrind.installed
           COMMAND /bin/sh -c "echo 'SKIPPED: oclgrind is missing, so are the oclgrind.* tests (tools/setup.sh installs it)'; [ \"$CI\" = true ] && exit 1; exit 77")
  set_tests_properties(oclgrind.installed PROPERTIES LABELS oclgrind SKIP_RETURN_CODE 77)
endif()
function(handsplat_oclgrind_test name filter)
  if(NOT HANDSPLAT_OCLGRIND)
    return()
  endif()
  cmake_parse_arguments(O "" "" "CHECKS" ${ARGN})
  if(NOT O_CHECKS)
    set(O_CHECKS --data-races --uninitialized --check-api)
  endif()
  string(REPLACE ";" "," checks "${O_CHECKS}")
  string(REPLACE "." "_" exe "test_${name}")
  add_test(NAME oclgrind.${name}
           COMMAND ${CMAKE_COMMAND} -DOCLGRIND=${HANDSPLAT_OCLGRIND} "-DCHECKS=${checks}"
                   -DLOG=${CMAKE_CURRENT_BINARY_DIR}/oclgrind_${exe}.log -DEXE=$<TARGET_FILE:${exe}> -DFILTER=${filter}
                   -P ${PROJECT_SOURCE_DIR}/tests/support/oclgrind_check.cmake)
  # HANDSPLAT_DEVICE emptied: under Oclgrind its simulator is the only device. A cache folder per
  # set of checks: binaries built with other Oclgrind build options must not be loaded.
  string(MD5 cache_tag "${checks}")
  set_tests_properties(oclgrind.${name} PROPERTIES LABELS oclgrind
                       ENVIRONMENT "HANDSPLAT_SOURCE_DIR=${PROJECT_SOURCE_DIR};HANDSPLAT_DEVICE=;XDG_CACHE_HOME=${CMAKE_BINARY_DIR}/oclgrind_cache/${cache_tag}")
endfunction()

foreach(area IN ITEMS cl ref io models ops eval train batch cli tools view style)
  if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/${area}/CMakeLists.txt")
    add_subdirectory(${area})
  endif()
endforeach()
