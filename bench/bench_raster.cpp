// Rasterizer benchmarks on the seeded scenes of handsplat/ref/raster/random_scene.hpp:
// N = 10k, 100k, 1M Gaussians at 256², 512², 1024². Forward and forward+backward report wall time
// after the queue finishes; per-stage device time (projection, sort, forward, backward) comes from
// profiling events. Counters: Gaussians/s, sorted keys/s (tile pairs), α evaluations/s (pixel-
// Gaussian pairs walked), and the speed-up over the single-threaded C++ reference (binned, double)
// timed once per scene in the same run.
#include <chrono>
#include <map>
#include <numeric>

#include "bench_support.hpp"
#include "handsplat/ops/raster/rasterizer.hpp"
#include "handsplat/ops/sort/radix_sort.hpp"
#include "handsplat/ref/raster/rasterize.hpp"
#include "support/raster_scenes.hpp"

namespace handsplat::bench {
namespace {

using Clock = std::chrono::steady_clock;

struct Scene {
  raster::Camera camera;
  raster::Gaussians gaussians;
};

const Scene& scene(size_t n, int res) {
  static std::map<std::pair<size_t, int>, Scene> cache;
  auto key = std::make_pair(n, res);
  if (auto it = cache.find(key); it != cache.end()) return it->second;
  test::SceneSpec s;
  s.count = n;
  s.width = s.height = res;
  s.seed = 2024;
  Scene sc;
  sc.camera = test::scene_camera(s);
  sc.gaussians = test::random_scene(s, sc.camera);
  return cache.emplace(key, std::move(sc)).first->second;
}

// Seconds the single-threaded reference takes for the forward image (once per scene).
double reference_seconds(size_t n, int res) {
  static std::map<std::pair<size_t, int>, double> cache;
  auto key = std::make_pair(n, res);
  if (auto it = cache.find(key); it != cache.end()) return it->second;
  const auto& sc = scene(n, res);
  const auto gd = ref::to_double(sc.gaussians);
  ref::RenderOptions o;
  o.binned = true;
  const auto t0 = Clock::now();
  const auto img = ref::render_reference(sc.camera, gd, {0, 0, 0}, o);
  benchmark::DoNotOptimize(img.color.data());
  const double s = std::chrono::duration<double>(Clock::now() - t0).count();
  cache[key] = s;
  return s;
}

double stage_ms(const std::vector<ocl::KernelTiming>& t, std::initializer_list<const char*> prefixes) {
  double ms = 0;
  for (const auto& k : t)
    for (const char* p : prefixes)
      if (k.name.rfind(p, 0) == 0) ms += k.total_ms;
  return ms;
}

void run(benchmark::State& state, bool backward, bool deterministic = false,
         ops::RasterShape shape = ops::RasterShape::kAuto) {
  const size_t n = static_cast<size_t>(state.range(0));
  const int res = static_cast<int>(state.range(1));
  const auto& sc = scene(n, res);
  auto& ctx = context();
  ocl::Profiler profiler;
  auto q = ctx.make_queue(&profiler);
  ops::RasterOptions options;
  options.deterministic = deterministic;
  options.shape = shape;
  ops::Rasterizer r(ctx, options);
  ops::DeviceGaussians g;
  g.upload(ctx, q, sc.gaussians);
  ops::RasterFrame f;
  const std::vector<float> bg = {0.f, 0.f, 0.f};
  const size_t P = static_cast<size_t>(res) * res;
  ocl::DeviceBuffer<float> v_color(ctx, P * 3);
  v_color.fill(q, 1.f / static_cast<float>(P));
  ops::DeviceGaussianGrads grads;
  auto step = [&] {
    r.forward(q, g, sc.camera, bg, f);
    if (backward) r.backward(q, g, f, v_color, nullptr, nullptr, grads);
    q.finish();
  };
  step();  // builds programs, sizes buffers, specialises work-group functions
  step();
  profiler.clear();
  double wall = 0;
  for (auto _ : state) {
    const auto t0 = Clock::now();
    step();
    const double dt = std::chrono::duration<double>(Clock::now() - t0).count();
    wall += dt;
    state.SetIterationTime(dt);
  }
  const auto timings = profiler.collect();
  const double it = static_cast<double>(state.iterations());
  const auto counts = f.final_count.read(q);
  const double evaluations = std::accumulate(counts.begin(), counts.end(), 0.0);
  state.counters["pairs"] = static_cast<double>(f.pairs);
  state.counters["evals_per_px"] = evaluations / static_cast<double>(P);
  state.counters["project_ms"] = stage_ms(timings, {"project_gaussians"}) / it -
                                 (backward ? stage_ms(timings, {"project_gaussians_backward"}) / it : 0);
  state.counters["sort_ms"] = stage_ms(timings, {"radix_", "scan_", "iota", "gather_", "emit_", "tile_ranges"}) / it;
  state.counters["forward_ms"] = stage_ms(timings, {"rasterize_forward"}) / it;
  if (backward)
    state.counters["backward_ms"] = stage_ms(timings, {"rasterize_backward", "project_gaussians_backward"}) / it;
  state.counters["gaussians_per_s"] =
      benchmark::Counter(static_cast<double>(n), benchmark::Counter::kIsIterationInvariantRate);
  state.counters["keys_per_s"] =
      benchmark::Counter(static_cast<double>(f.pairs), benchmark::Counter::kIsIterationInvariantRate);
  state.counters["evals_per_s"] = benchmark::Counter(evaluations, benchmark::Counter::kIsIterationInvariantRate);
  // The single-threaded reference takes minutes beyond 100k Gaussians at 512²: time it up to there.
  if (!backward && n <= 100'000 && res <= 512) {
    const double ref_s = reference_seconds(n, res);
    state.counters["ref_forward_s"] = ref_s;
    state.counters["speedup_vs_ref"] = ref_s * it / std::max(1e-9, wall);
  }
  state.SetLabel(context().info().name + " (" + ops::shape_name(r.options().shape) + " shape)");
}

void BM_RasterForward(benchmark::State& s) { run(s, false); }
void BM_RasterForwardBackward(benchmark::State& s) { run(s, true); }
void BM_RasterForwardBackwardDeterministic(benchmark::State& s) { run(s, true, true); }
// Both compositing shapes on the same device, whatever it would choose (range(2): 1 lanes, 2 pixel).
void BM_RasterShapeForward(benchmark::State& s) {
  run(s, false, false, s.range(2) == 1 ? ops::RasterShape::kLanes : ops::RasterShape::kPixel);
}
void BM_RasterShapeForwardBackward(benchmark::State& s) {
  run(s, true, false, s.range(2) == 1 ? ops::RasterShape::kLanes : ops::RasterShape::kPixel);
}

// The tile-list sort alone, with the digit tables in local memory (range(2) = 1) or in global
// memory (0, the earlier kernels): n keys of `bits` random bits (32: the depth sort of 1M Gaussians;
// 10: tile keys of a 512² image in 16x16 tiles, 27M of them for 1M Gaussians), device time of the
// sort's kernels.
void BM_RadixSort(benchmark::State& state) {
  const size_t n = static_cast<size_t>(state.range(0));
  const int bits = static_cast<int>(state.range(1));
  auto& ctx = context();
  ocl::Profiler profiler;
  auto q = ctx.make_queue(&profiler);
  ops::RadixSort sorter(ctx, state.range(2) == 1);
  std::vector<cl_uint> keys(n);
  uint32_t x = 12345;
  for (auto& k : keys) {
    x = x * 1664525u + 1013904223u;
    k = bits == 32 ? x : x >> (32 - bits);
  }
  ocl::DeviceBuffer<cl_uint> dk(ctx, n), dv(ctx, n), sk(ctx, n), sv(ctx, n);
  auto step = [&] {
    dk.write(q, keys);  // not timed: device time of the sort's kernels only
    sorter.iota(q, dv, n);
    sorter.sort(q, dk, dv, sk, sv, n, bits);
    q.finish();
  };
  step();
  profiler.clear();
  for (auto _ : state) {
    step();
    const auto t = profiler.collect();
    profiler.clear();
    state.SetIterationTime(stage_ms(t, {"radix_", "scan_"}) / 1e3);
  }
  state.counters["keys_per_s"] =
      benchmark::Counter(static_cast<double>(n), benchmark::Counter::kIsIterationInvariantRate);
  state.SetLabel(context().info().name + (state.range(2) == 1 ? " (local digit tables)" : " (global digit tables)"));
}

void sizes(benchmark::internal::Benchmark* b) {
  if (smoke()) {
    b->Args({1000, 64});
    return;
  }
  for (int64_t n : {10'000, 100'000, 1'000'000})
    for (int64_t res : {256, 512, 1024}) b->Args({n, res});
}

BENCHMARK(BM_RasterForward)
    ->Apply(sizes)
    ->UseManualTime()
    ->Unit(benchmark::kMillisecond)
    ->MinTime(smoke() ? 0.01 : 0.5);
BENCHMARK(BM_RasterForwardBackward)
    ->Apply(sizes)
    ->UseManualTime()
    ->Unit(benchmark::kMillisecond)
    ->MinTime(smoke() ? 0.01 : 0.5);
BENCHMARK(BM_RasterForwardBackwardDeterministic)
    ->Apply(sizes)
    ->UseManualTime()
    ->Unit(benchmark::kMillisecond)
    ->MinTime(smoke() ? 0.01 : 0.5);

void shape_sizes(benchmark::internal::Benchmark* b) {
  for (int64_t shape : {1, 2}) {
    if (smoke()) {
      b->Args({1000, 64, shape});
      continue;
    }
    b->Args({10'000, 256, shape});
    b->Args({100'000, 512, shape});
  }
}
BENCHMARK(BM_RasterShapeForward)
    ->Apply(shape_sizes)
    ->UseManualTime()
    ->Unit(benchmark::kMillisecond)
    ->MinTime(smoke() ? 0.01 : 0.5);
BENCHMARK(BM_RasterShapeForwardBackward)
    ->Apply(shape_sizes)
    ->UseManualTime()
    ->Unit(benchmark::kMillisecond)
    ->MinTime(smoke() ? 0.01 : 0.5);

void sort_sizes(benchmark::internal::Benchmark* b) {
  // Global then local for each size, so the two run side by side.
  for (auto [n, bits] :
       smoke() ? std::vector<std::pair<int64_t, int64_t>>{{5000, 32}}
               : std::vector<std::pair<int64_t, int64_t>>{{1'000'000, 32}, {4'000'000, 10}, {27'000'000, 10}})
    for (int64_t local : {0, 1}) b->Args({n, bits, local});
}
BENCHMARK(BM_RadixSort)
    ->Apply(sort_sizes)
    ->UseManualTime()
    ->Unit(benchmark::kMillisecond)
    ->MinTime(smoke() ? 0.01 : 0.5);

}  // namespace
}  // namespace handsplat::bench

BENCHMARK_MAIN();
