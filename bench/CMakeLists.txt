# One Google Benchmark binary per area; run with --benchmark_format=json. bench.smoke runs each briefly.
# Each links the layer it measures (and the references where it checks against them or borrows their
# seeded inputs), like the tests.
function(handsplat_add_bench name)
  cmake_parse_arguments(B "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(bench_${name} ${B_SOURCES})
  target_include_directories(bench_${name} PRIVATE "${PROJECT_SOURCE_DIR}/bench" "${PROJECT_SOURCE_DIR}/tests")
  target_link_libraries(bench_${name} PRIVATE ${B_LIBS} benchmark::benchmark handsplat_warnings)
  if(HANDSPLAT_BUILD_TESTS)
    add_test(NAME bench.smoke.${name} COMMAND bench_${name} --benchmark_min_time=0.01)
    set_tests_properties(bench.smoke.${name} PROPERTIES ENVIRONMENT "HANDSPLAT_BENCH_SMOKE=1")
  endif()
endfunction()

handsplat_add_bench(cl SOURCES bench_cl.cpp LIBS handsplat_cl)
handsplat_add_bench(raster SOURCES bench_raster.cpp LIBS handsplat_ops handsplat_ref)
handsplat_add_bench(nn SOURCES bench_nn.cpp LIBS handsplat_ops handsplat_ref)
handsplat_add_bench(agent SOURCES bench_agent.cpp LIBS handsplat_ops)
handsplat_add_bench(loss SOURCES bench_loss.cpp LIBS handsplat_ops handsplat_ref)
handsplat_add_bench(train SOURCES bench_train.cpp LIBS handsplat_train)
