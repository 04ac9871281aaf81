// Runtime benchmarks: axpy memory bandwidth (device time from profiling events; compare with
// clpeak's global-memory figure) and program start-up, cold compile versus the on-disk binary cache.
#include <filesystem>

#include "bench_support.hpp"
#include "handsplat/cl/buffer.hpp"
#include "handsplat/cl/kernel_source.hpp"

namespace handsplat::bench {
namespace {

void BM_Axpy(benchmark::State& state) {
  auto& ctx = context();
  ocl::Profiler profiler;
  auto q = ctx.make_queue(&profiler);
  const size_t n = static_cast<size_t>(state.range(0));
  ocl::DeviceBuffer<float> x(ctx, n), y(ctx, n);
  x.fill(q, 1.f);
  y.fill(q, 0.f);
  ocl::Kernel k(ctx.program("util/axpy.cl"), "axpy");
  k.args(static_cast<cl_uint>(n), 0.5f, x.get(), y.get());
  const cl::NDRange global(ocl::round_up((n + 15) / 16, 64)), local(64);
  q.launch(k, global, local);  // warm-up
  q.finish();
  profiler.clear();
  for (auto _ : state) {
    q.launch(k, global, local);
    q.finish();
    state.SetIterationTime(profiler.total_ms("axpy") * 1e-3);
    profiler.clear();
  }
  state.SetBytesProcessed(static_cast<int64_t>(state.iterations() * n * 3 * sizeof(float)));
  state.SetItemsProcessed(static_cast<int64_t>(state.iterations() * n));
  label_device(state);
}
BENCHMARK(BM_Axpy)->Arg(1 << 20)->Arg(1 << 24)->UseManualTime()->Unit(benchmark::kMillisecond);

// Builds every embedded .cl file in a fresh context: cold = no disk cache, warm = cache populated.
void build_all(const ocl::ContextOptions& options) {
  ocl::Context ctx(options);
  for (const auto& f : ocl::kernel_files())
    if (f.size() > 3 && f.ends_with(".cl")) ctx.program(f);
}

void BM_ProgramStartup(benchmark::State& state) {
  const bool warm = state.range(0) != 0;
  ocl::ContextOptions options;
  const auto dir = std::filesystem::temp_directory_path() / "handsplat-bench-cache";
  options.cache_dir = dir;
  options.disk_cache = warm;
  if (warm) build_all(options);  // populate
  for (auto _ : state) build_all(options);
  std::filesystem::remove_all(dir);
  state.SetLabel(warm ? "warm (binary cache)" : "cold (compile)");
}
BENCHMARK(BM_ProgramStartup)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->Iterations(3);

}  // namespace
}  // namespace handsplat::bench

BENCHMARK_MAIN();
