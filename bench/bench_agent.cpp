// Agent benchmarks at the paper's size (50k Gaussians, R = 256, C = 32, HUGS decoders 96-64-64-3,
// 96-128-128-10, 96-128-128-16, 16-joint LBS): device time per stage from profiling events, forward and
// backward separately, and the MLP's achieved FLOP/s (compare with clpeak's float16 figure).
// HANDSPLAT_BENCH_SMOKE=1 shrinks everything. Partners: include/handsplat/ops/agent/agent_ops.hpp.
#include <random>

#include "bench_support.hpp"
#include "handsplat/models/pose_transforms.hpp"
#include "handsplat/ops/agent/agent_ops.hpp"

namespace handsplat::bench {
namespace {

std::vector<float> random_f(std::mt19937& rng, size_t n, float lo, float hi) {
  std::uniform_real_distribution<float> u(lo, hi);
  std::vector<float> v(n);
  for (auto& x : v) x = u(rng);
  return v;
}

struct Decoder {
  std::vector<ops::Dense> layers;
  std::vector<ocl::DeviceBuffer<float>> W, b, z, y, vW, vb, vx;
};

struct AgentBench {
  size_t n;
  int R, C;
  ocl::Profiler profiler;
  ocl::Queue q;
  ops::TriplaneSampler tp;
  ops::Pose pose;
  std::vector<Decoder> dec;
  ocl::DeviceBuffer<float> planes, pts, feats, v_feats, v_planes, v_pts, quats, scales, w, means_o, quats_o, scales_o;
  ocl::DeviceBuffer<float> v_means, v_quats, v_scales;
  std::vector<float> A, Q;
  double mlp_fwd_flops = 0, mlp_bwd_flops = 0;

  AgentBench(size_t n_, int R_, int C_)
      : n(n_),
        R(R_),
        C(C_),
        q(context().make_queue(&profiler)),
        tp(context(), R, C, {-.1f, -.1f, -.1f}, {.1f, .1f, .1f}),
        pose(context()) {
    auto& ctx = context();
    std::mt19937 rng(1);
    const size_t n_pad = ops::padded_count(n);
    planes = ocl::DeviceBuffer<float>(ctx, q, random_f(rng, tp.plane_floats(), -1, 1));
    pts = ocl::DeviceBuffer<float>(ctx, q, random_f(rng, n * 3, -.1f, .1f));
    quats = ocl::DeviceBuffer<float>(ctx, q, random_f(rng, n * 4, -1, 1));
    scales = ocl::DeviceBuffer<float>(ctx, q, random_f(rng, n * 3, .001f, .01f));
    w = ocl::DeviceBuffer<float>(ctx, q, random_f(rng, n * 16, 0, 1.f / 16));
    v_feats = ocl::DeviceBuffer<float>(ctx, q, std::vector<float>(3 * C * n_pad, 1e-3f));
    for (auto* b : {&v_means, &v_scales}) *b = ocl::DeviceBuffer<float>(ctx, q, random_f(rng, n * 3, -1, 1));
    v_quats = ocl::DeviceBuffer<float>(ctx, q, random_f(rng, n * 4, -1, 1));
    std::vector<double> Ad;
    for (int k = 0; k < 16; ++k) {
      const auto a = models::rigid_transform(Eigen::Vector3d::Random(), Eigen::Vector3d::Random() * 0.1, 1.0);
      Ad.insert(Ad.end(), a.begin(), a.end());
    }
    const auto Qd = models::joint_quats(16, Ad);
    A.assign(Ad.begin(), Ad.end());
    Q.assign(Qd.begin(), Qd.end());
    const int F = 3 * C;
    for (const std::vector<int>& dims : {std::vector<int>{F, 64, 64, 3}, {F, 128, 128, 10}, {F, 128, 128, 16}}) {
      Decoder d;
      for (size_t l = 0; l + 1 < dims.size(); ++l) {
        const bool last = l + 2 == dims.size();
        d.layers.emplace_back(ctx, dims[l], dims[l + 1], !last);
        d.W.emplace_back(ctx, q, random_f(rng, static_cast<size_t>(dims[l]) * dims[l + 1], -.1f, .1f));
        d.b.emplace_back(ctx, q, random_f(rng, dims[l + 1], -.1f, .1f));
        d.z.emplace_back();
        d.y.emplace_back();
        d.vW.emplace_back();
        d.vb.emplace_back();
        d.vx.emplace_back();
        mlp_fwd_flops += d.layers.back().forward_flops(n_pad);
        mlp_bwd_flops += d.layers.back().backward_flops(n_pad);
      }
      dec.push_back(std::move(d));
    }
  }

  void forward() {
    const size_t n_pad = ops::padded_count(n);
    tp.forward(q, planes, pts, n, feats);
    for (auto& d : dec)
      for (size_t l = 0; l < d.layers.size(); ++l)
        d.layers[l].forward(q, l ? d.y[l - 1] : feats, d.W[l], d.b[l], n_pad, d.z[l], d.y[l]);
    pose.forward(q, 16, A, Q, 1.f, pts, quats, scales, w, n, means_o, quats_o, scales_o);
  }
  void backward() {
    const size_t n_pad = ops::padded_count(n);
    for (auto& d : dec)
      for (size_t l = d.layers.size(); l-- > 0;) {
        const auto& vy = l + 1 == d.layers.size() ? d.y[l] : d.vx[l + 1];  // the head's gradient stands in for dL/dy
        d.layers[l].backward(q, l ? d.y[l - 1] : feats, d.W[l], d.z[l], vy, n_pad, &d.vx[l], d.vW[l], d.vb[l]);
      }
    tp.backward(q, planes, pts, n, v_feats, v_planes, v_pts);
    ops::PoseGradBuffers g;
    pose.backward(q, 16, 1.f, pts, quats, w, n, v_means, v_quats, v_scales, g);
  }
};

void report(benchmark::State& state, AgentBench& b, bool fwd) {
  const auto t = b.profiler.collect();
  double total = 0, mlp = 0;
  for (const auto& k : t) {
    total += k.total_ms;
    if (k.name.rfind("dense", 0) == 0) mlp += k.total_ms;
    state.counters[k.name + "_ms"] = benchmark::Counter(k.total_ms, benchmark::Counter::kAvgIterations);
  }
  const double flops = fwd ? b.mlp_fwd_flops : b.mlp_bwd_flops;
  state.counters["mlp_GFLOPs"] = mlp > 0 ? flops * state.iterations() / (mlp * 1e-3) * 1e-9 : 0;
  state.counters["device_ms"] = benchmark::Counter(total, benchmark::Counter::kAvgIterations);
  state.SetItemsProcessed(static_cast<int64_t>(state.iterations() * b.n));
  label_device(state);
}

void BM_AgentForward(benchmark::State& state) {
  AgentBench b(smoke() ? 500 : 50000, smoke() ? 16 : 256, smoke() ? 8 : 32);
  b.forward();
  b.q.finish();
  b.profiler.collect();
  b.profiler.clear();
  double before = 0;  // the profiler's totals are cumulative
  for (auto _ : state) {
    b.forward();
    b.q.finish();
    const double now = b.profiler.total_ms();
    state.SetIterationTime((now - before) * 1e-3);
    before = now;
  }
  report(state, b, true);
}
BENCHMARK(BM_AgentForward)->UseManualTime()->Unit(benchmark::kMillisecond);

void BM_AgentBackward(benchmark::State& state) {
  AgentBench b(smoke() ? 500 : 50000, smoke() ? 16 : 256, smoke() ? 8 : 32);
  b.forward();
  b.backward();
  b.q.finish();
  b.profiler.collect();
  b.profiler.clear();
  double before = 0;  // the profiler's totals are cumulative
  for (auto _ : state) {
    b.backward();
    b.q.finish();
    const double now = b.profiler.total_ms();
    state.SetIterationTime((now - before) * 1e-3);
    before = now;
  }
  report(state, b, false);
}
BENCHMARK(BM_AgentBackward)->UseManualTime()->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace handsplat::bench

BENCHMARK_MAIN();
