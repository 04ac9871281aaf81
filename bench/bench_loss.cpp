// Loss benchmarks: forward+backward device time (profiling events) per term — masked SSIM, the mask
// loss at 256², 512², 1024² RGB; L_LBS, L_color, L_scale per 10⁵ Gaussians; Adam per 10⁶ parameters;
// the joint stage's contact along the ray (host, wall time) for one hand. Items are pixels (or
// Gaussians, parameters, points). HANDSPLAT_BENCH_SMOKE=1 keeps sizes tiny.
// Partners: host/ops/loss/, host/ops/optim/, docs/losses.md.
#include <random>

#include "bench_support.hpp"
#include "handsplat/cl/buffer.hpp"
#include "handsplat/ops/loss/gaussian_reg.hpp"
#include "handsplat/ops/loss/lbs_loss.hpp"
#include "handsplat/ops/loss/mask_loss.hpp"
#include "handsplat/ops/loss/ray_contact_loss.hpp"
#include "handsplat/ops/loss/ssim.hpp"
#include "handsplat/ops/optim/adam.hpp"
#include "handsplat/ref/random_inputs.hpp"

namespace handsplat::bench {
namespace {

using ref::uniform;

int64_t side(const benchmark::State& state) { return smoke() ? 24 : state.range(0); }

// Runs fn once (compile), once more (warm-up), then times each iteration by its kernels' device time.
template <class F>
void device_loop(benchmark::State& state, ocl::Profiler& profiler, ocl::Queue& q, F&& fn) {
  fn();
  fn();
  q.finish();
  profiler.collect();
  profiler.clear();
  for (auto _ : state) {
    fn();
    q.finish();
    profiler.collect();
    state.SetIterationTime(profiler.total_ms() * 1e-3);
    profiler.clear();
  }
}

struct Images {
  int H, W;
  ocl::DeviceBuffer<float> pred, gt, mask, umask, grad;
  Images(ocl::Context& ctx, ocl::Queue& q, int h, int w) : H(h), W(w) {
    const size_t P = static_cast<size_t>(h) * w;
    pred = ocl::DeviceBuffer<float>(ctx, q, uniform(3 * P, 1));
    gt = ocl::DeviceBuffer<float>(ctx, q, uniform(3 * P, 2));
    mask = ocl::DeviceBuffer<float>(ctx, P);
    umask = ocl::DeviceBuffer<float>(ctx, P);
    grad = ocl::DeviceBuffer<float>(ctx, 3 * P);
    mask.fill(q, 1.f);
    umask.fill(q, 1.f);
    grad.fill(q, 0.f);
  }
};

void BM_Ssim(benchmark::State& state) {
  auto& ctx = context();
  ocl::Profiler profiler;
  auto q = ctx.make_queue(&profiler);
  const int s = static_cast<int>(side(state));
  Images im(ctx, q, s, s);
  ops::SsimLoss loss(ctx);
  device_loop(state, profiler, q, [&] { loss.forward_backward(q, im.pred, im.gt, im.mask, 3, s, s, 0.2f, im.grad); });
  state.SetItemsProcessed(state.iterations() * s * s);
  label_device(state);
}
BENCHMARK(BM_Ssim)->Arg(256)->Arg(512)->Arg(1024)->UseManualTime()->Unit(benchmark::kMillisecond);

void BM_MaskLoss(benchmark::State& state) {
  auto& ctx = context();
  ocl::Profiler profiler;
  auto q = ctx.make_queue(&profiler);
  const int s = static_cast<int>(side(state));
  Images im(ctx, q, s, s);
  ops::MaskLoss loss(ctx);
  device_loop(state, profiler, q,
              [&] { loss.forward_backward(q, im.pred, im.gt, im.mask, im.umask, 3, s, s, im.grad); });
  state.SetItemsProcessed(state.iterations() * s * s);
  state.SetBytesProcessed(state.iterations() * s * s * 3 * 6 * 4);  // pred, gt, grad r/w, 2 terms written
  label_device(state);
}
BENCHMARK(BM_MaskLoss)->Arg(256)->Arg(512)->Arg(1024)->UseManualTime()->Unit(benchmark::kMillisecond);

size_t gaussians() { return smoke() ? 1000 : 100000; }

void BM_LbsLoss(benchmark::State& state) {
  auto& ctx = context();
  ocl::Profiler profiler;
  auto q = ctx.make_queue(&profiler);
  const size_t n = gaussians();
  ocl::DeviceBuffer<float> w(ctx, q, uniform(n * 16, 3)), t(ctx, q, uniform(n * 16, 4)), g(ctx, n * 16);
  g.fill(q, 0.f);
  ops::LbsLoss loss(ctx);
  device_loop(state, profiler, q, [&] { loss.forward_backward(q, w, t, n, 1000.f, g); });
  state.SetItemsProcessed(static_cast<int64_t>(state.iterations() * n));
  label_device(state);
}
BENCHMARK(BM_LbsLoss)->UseManualTime()->Unit(benchmark::kMillisecond);

void BM_ColorScale(benchmark::State& state) {
  auto& ctx = context();
  ocl::Profiler profiler;
  auto q = ctx.make_queue(&profiler);
  const size_t n = gaussians();
  ocl::DeviceBuffer<float> c(ctx, q, uniform(n * 3, 5)), s(ctx, q, uniform(n * 3, 6)), gc(ctx, n * 3), gs(ctx, n * 3);
  gc.fill(q, 0.f);
  gs.fill(q, 0.f);
  ops::GaussianReg reg(ctx);
  device_loop(state, profiler, q, [&] {
    reg.color_loss(q, c, n, 3, 0.1f, gc);
    reg.scale_loss(q, s, n, 100.f, gs);
  });
  state.SetItemsProcessed(static_cast<int64_t>(state.iterations() * n));
  label_device(state);
}
BENCHMARK(BM_ColorScale)->UseManualTime()->Unit(benchmark::kMillisecond);

void BM_Adam(benchmark::State& state) {
  auto& ctx = context();
  ocl::Profiler profiler;
  auto q = ctx.make_queue(&profiler);
  const size_t n = smoke() ? 10000 : 1000000;
  ocl::DeviceBuffer<float> p(ctx, q, uniform(n, 7)), g(ctx, q, uniform(n, 8));
  ops::Adam adam(ctx, {{"means", 0, n / 4, 1.6e-4f}, {"rest", n / 4, n - n / 4, 1e-4f}}, n);
  int it = 0;
  device_loop(state, profiler, q, [&] { adam.step(q, p, g, it++); });
  state.SetItemsProcessed(static_cast<int64_t>(state.iterations() * n));
  state.SetBytesProcessed(static_cast<int64_t>(state.iterations() * n * 4 * 8));  // check + p, g, m, v read/write
  label_device(state);
}
BENCHMARK(BM_Adam)->UseManualTime()->Unit(benchmark::kMillisecond);

// One hand-frame of the joint stage's contact along the camera's axis: a hand mesh's 778 vertices 4 cm in front
// of a bottle-sized box (7 x 20 x 7 cm, its signed distance on the joint stage's 64-cell grid), the
// search at the joint stage's 4 mm over ±15 cm, its root then bisected. Host time per call.
void BM_RayContactOneHand(benchmark::State& state) {
  ops::SdfVertices v(8, 3);
  for (int k = 0; k < 8; ++k) v.row(k) << (k & 1 ? 0.035 : -0.035), (k & 2 ? 0.1 : -0.1), (k & 4 ? 0.035 : -0.035);
  ops::SdfFaces f(12, 3);
  f << 0, 2, 1, 1, 2, 3, 4, 5, 6, 5, 7, 6, 0, 1, 4, 1, 5, 4, 2, 6, 3, 3, 6, 7, 0, 4, 2, 2, 4, 6, 1, 3, 5, 3, 7, 5;
  const ops::SdfGrid grid(v, f, {64, 2});
  ops::PenetrationInput in;
  in.translation = Eigen::Vector3d(0, 0, 0.5);
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(-1, 1);
  const int n = smoke() ? 16 : 778;
  for (int i = 0; i < n; ++i)
    for (float c : {0.04f * u(rng), 0.05f * u(rng), 0.425f + 0.02f * u(rng)}) in.points.push_back(c);
  const ops::RayContactOptions o{50.0, 0.08, 0.15, 0.004};
  double shift = 0;
  for (auto _ : state)
    benchmark::DoNotOptimize(shift += ops::ray_contact_loss(grid, in, Eigen::Vector3d::UnitZ(), o).shift);
  state.SetItemsProcessed(static_cast<int64_t>(state.iterations()) * n);
}
BENCHMARK(BM_RayContactOneHand)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace handsplat::bench

BENCHMARK_MAIN();
