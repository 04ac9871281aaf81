// LPIPS-VGG benchmarks: conv3x3 forward and input-gradient at the VGG16 layer sizes of a 128x128
// patch (device time from profiling events, GFLOP/s to compare with clpeak's float16 figure), and
// the whole LPIPS forward + backward at 128x128 and 256x256 with full VGG16 widths (wall time), and a
// training step's LPIPS on a 256² frame, whole or on the released code's windows.
// Partners: ops/nn/layers.hpp, ops/loss/lpips.hpp. HANDSPLAT_BENCH_SMOKE=1 shrinks every size.
#include <chrono>
#include <random>

#include "bench_support.hpp"
#include "handsplat/ops/loss/image_patch.hpp"
#include "handsplat/ops/loss/lpips.hpp"
#include "handsplat/ops/nn/layers.hpp"
#include "handsplat/ref/nn/vgg.hpp"

namespace handsplat::bench {
namespace {

std::vector<float> random_floats(size_t n, uint32_t seed, float lo, float hi) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(lo, hi);
  std::vector<float> v(n);
  for (auto& x : v) x = u(rng);
  return v;
}

// Args: cin, cout, spatial size, conv_co, backward (0/1).
void BM_Conv3x3(benchmark::State& state) {
  auto& ctx = context();
  ocl::Profiler profiler;
  auto q = ctx.make_queue(&profiler);
  int cin = static_cast<int>(state.range(0)), cout = static_cast<int>(state.range(1)),
      s = static_cast<int>(state.range(2));
  if (smoke()) {
    cin = std::min(cin, 8);
    cout = std::min(cout, 8);
    s = std::min(s, 16);
  }
  ops::nn::NnOptions o;
  o.conv_co = static_cast<int>(state.range(3));
  const bool backward = state.range(4) != 0;
  ops::nn::NnLayers layers(ctx, o);
  vgg::ConvParams p;
  p.cin = cin;
  p.cout = cout;
  p.weight = random_floats(static_cast<size_t>(cin) * cout * 9, 1, -0.1f, 0.1f);
  p.bias = random_floats(cout, 2, -0.1f, 0.1f);
  const auto conv = layers.upload_conv(q, p);
  const auto host_in = random_floats(static_cast<size_t>(backward ? cout : cin) * s * s, 3, -1.f, 1.f);
  ocl::DeviceBuffer<float> in(ctx, q, std::span<const float>(host_in)), out;
  auto run = [&] {
    if (backward)
      layers.conv3x3_backward_input(q, conv, in, s, s, out);
    else
      layers.conv3x3_forward(q, conv, in, s, s, true, out);
  };
  run();  // compile + first launch
  run();  // warm-up
  q.finish();
  profiler.clear();
  double seconds = 0.0;
  for (auto _ : state) {
    run();
    q.finish();
    const double t = profiler.total_ms("conv3x3") * 1e-3;  // a prefix: conv3x3_flat included
    state.SetIterationTime(t);
    seconds += t;
    profiler.clear();
  }
  const double flops = ops::nn::conv3x3_flops(cin, cout, s, s);
  state.counters["GFLOP/s"] = seconds > 0 ? flops * static_cast<double>(state.iterations()) / seconds * 1e-9 : 0.0;
  state.SetItemsProcessed(static_cast<int64_t>(state.iterations()) * s * s);
  state.SetLabel(context().info().name + (backward ? " input-grad" : " forward"));
}

void conv_args(benchmark::internal::Benchmark* b) {
  // VGG16 layers at a 128x128 patch: conv1_1, conv1_2, conv2_2, conv3_3, conv4_3, conv5_3.
  const int layers[][3] = {{3, 64, 128}, {64, 64, 128}, {128, 128, 64}, {256, 256, 32}, {512, 512, 16}, {512, 512, 8}};
  for (int bwd : {0, 1})
    for (const auto& l : layers) b->Args({l[0], l[1], l[2], 16, bwd});
  b->Args({64, 64, 128, 8, 0});
  b->Args({256, 256, 32, 8, 0});
  b->Args({64, 64, 128, 4, 0});
}
BENCHMARK(BM_Conv3x3)->Apply(conv_args)->UseManualTime()->Unit(benchmark::kMillisecond);

// Args: patch size, conv_co. Full VGG16 widths with random weights; forward (pred vs a fixed
// target) + backward, wall time after the queue finishes.
void BM_LpipsForwardBackward(benchmark::State& state) {
  auto& ctx = context();
  auto q = ctx.make_queue();
  const int s = smoke() ? 16 : static_cast<int>(state.range(0));
  vgg::VggConfig cfg = vgg::VggConfig::vgg16();
  if (smoke()) cfg.blocks = {{4, 4}, {8, 8}, {8, 8, 8}, {8, 8, 8}, {8, 8, 8}};
  ops::nn::NnOptions o;
  o.conv_co = static_cast<int>(state.range(1));
  ops::Lpips lp(ctx, q, ref::nn::random_lpips_weights(cfg, 5), o);
  const auto p = random_floats(3 * static_cast<size_t>(s) * s, 6, 0.f, 1.f),
             t = random_floats(3 * static_cast<size_t>(s) * s, 7, 0.f, 1.f);
  ocl::DeviceBuffer<float> pred(ctx, q, std::span<const float>(p)), target(ctx, q, std::span<const float>(t)), v;
  lp.set_target(q, target, s, s);
  lp.forward(q, pred);  // compile + warm-up
  lp.backward(q, 1.f, v);
  q.finish();
  double seconds = 0.0;
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    lp.forward(q, pred);
    lp.backward(q, 1.f, v);
    q.finish();
    seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }
  // Forward on pred plus the input gradient of every convolution (the same FLOPs as forward).
  const double flops = 2.0 * ops::Lpips::trunk_flops(cfg, s, s);
  state.counters["GFLOP/s"] = seconds > 0 ? flops * static_cast<double>(state.iterations()) / seconds * 1e-9 : 0.0;
  state.SetLabel(context().info().name + " target cached; set_target adds one trunk forward");
}
BENCHMARK(BM_LpipsForwardBackward)
    ->Args({128, 16})
    ->Args({128, 8})
    ->Args({256, 16})
    ->Unit(benchmark::kMillisecond)
    ->Iterations(2);

// Args: windows, window size (0 windows: the whole frame). LPIPS as a training step costs it on a 256²
// frame: the target's trunk (a new frame each step), the prediction's forward and backward, on the
// whole frame or on each window (crop both, compare, add the gradient back), full VGG16 widths.
void BM_LpipsWindowsOfAFrame(benchmark::State& state) {
  auto& ctx = context();
  auto q = ctx.make_queue();
  const int frame = smoke() ? 32 : 256;
  const int n = static_cast<int>(state.range(0));
  const int s = smoke() ? 16 : static_cast<int>(state.range(1));
  vgg::VggConfig cfg = vgg::VggConfig::vgg16();
  if (smoke()) cfg.blocks = {{4, 4}, {8, 8}, {8, 8, 8}, {8, 8, 8}, {8, 8, 8}};
  ops::Lpips lp(ctx, q, ref::nn::random_lpips_weights(cfg, 5));
  ops::ImagePatch patch(ctx);
  const size_t N = 3 * static_cast<size_t>(frame) * frame;
  const auto p = random_floats(N, 6, 0.f, 1.f), t = random_floats(N, 7, 0.f, 1.f);
  ocl::DeviceBuffer<float> pred(ctx, q, std::span<const float>(p)), target(ctx, q, std::span<const float>(t));
  ocl::DeviceBuffer<float> v(ctx, q, std::vector<float>(N, 0.f)), pw, tw, vw;
  auto step = [&] {
    if (n == 0) {
      lp.forward(q, pred, target, frame, frame);
      lp.backward(q, 1.f, v, true);
      return;
    }
    for (int k = 0; k < n; ++k) {
      // Windows spread over the frame's diagonal (where they lie does not change the cost).
      const int o = (frame - s) * k / std::max(n - 1, 1);
      const ops::PatchWindow w{o, o, s};
      patch.crop(q, pred, 3, frame, frame, w, pw);
      patch.crop(q, target, 3, frame, frame, w, tw);
      lp.forward(q, pw, tw, s, s);
      vw.resize(ctx, pw.size());
      lp.backward(q, 1.f / static_cast<float>(n), vw, false);
      patch.add(q, vw, 3, frame, frame, w, v);
    }
  };
  step();  // compile + warm-up
  q.finish();
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    step();
    q.finish();
    state.SetIterationTime(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  }
  state.SetLabel(context().info().name + (n == 0 ? " whole 256² frame" : " windows of a 256² frame"));
}
BENCHMARK(BM_LpipsWindowsOfAFrame)
    ->Args({0, 0})
    ->Args({4, 64})
    ->Args({4, 128})
    ->UseManualTime()
    ->Unit(benchmark::kMillisecond)
    ->Iterations(2);

}  // namespace
}  // namespace handsplat::bench

BENCHMARK_MAIN();
