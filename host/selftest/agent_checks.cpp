// Selftest rows of the agents and the optimiser: posing by linear blend skinning (ops::Pose,
// forward and backward) against host/ref/agent/, and Adam over a few steps with two parameter
// groups against host/ref/optim/, on the cases of tests/ops/test_agent_kernels.cpp and
// tests/ops/test_optim_adam.cpp.
#include <fmt/format.h>

#include <cmath>
#include <random>

#include "checks.hpp"
#include "handsplat/models/pose_transforms.hpp"
#include "handsplat/ops/agent/agent_ops.hpp"
#include "handsplat/ops/optim/adam.hpp"
#include "handsplat/ref/agent/agent_ref.hpp"
#include "handsplat/ref/optim/adam.hpp"

namespace handsplat::selftest {
namespace {

std::vector<float> random_f(std::mt19937& rng, size_t n, float lo, float hi) {
  std::uniform_real_distribution<float> u(lo, hi);
  std::vector<float> v(n);
  for (auto& x : v) x = u(rng);
  return v;
}

void pose_case(CheckContext& c, int K, size_t n, unsigned seed) {
  std::mt19937 rng(seed);
  const float scale = K == 1 ? 1.7f : 1.f;
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<double> Ad;
  for (int k = 0; k < K; ++k) {
    const Eigen::Vector3d phi(2 * u(rng), 2 * u(rng), 2 * u(rng)), t(0.3 * u(rng), 0.3 * u(rng), 0.3 * u(rng));
    const auto a = models::rigid_transform(phi, t, scale);
    Ad.insert(Ad.end(), a.begin(), a.end());
  }
  const auto Qd = models::joint_quats(K, Ad);
  const std::vector<float> A(Ad.begin(), Ad.end()), Q(Qd.begin(), Qd.end());
  const auto x = random_f(rng, n * 3, -0.1f, 0.1f), q = random_f(rng, n * 4, -1.f, 1.f);
  const auto s = random_f(rng, n * 3, 0.001f, 0.01f);
  auto w = random_f(rng, n * K, 0.f, 1.f);
  for (size_t g = 0; g < n; ++g) {
    float sum = 0;
    for (int k = 0; k < K; ++k) sum += w[g * K + k];
    for (int k = 0; k < K; ++k) w[g * K + k] /= sum;
  }
  const auto vm = random_f(rng, n * 3, -1.f, 1.f), vq = random_f(rng, n * 4, -1.f, 1.f),
             vs = random_f(rng, n * 3, -1.f, 1.f);
  std::vector<float> means, quats, scales, gx, gq, gs, gw;
  ops::PoseGradBuffers grads;
  c.device([&] {
    ops::Pose pose(c.ctx);
    ocl::DeviceBuffer<float> dx(c.ctx, c.queue, x), dq(c.ctx, c.queue, q), ds(c.ctx, c.queue, s), dw(c.ctx, c.queue, w),
        dvm(c.ctx, c.queue, vm), dvq(c.ctx, c.queue, vq), dvs(c.ctx, c.queue, vs);
    ocl::DeviceBuffer<float> om, oq, os;
    pose.forward(c.queue, K, A, Q, scale, dx, dq, ds, dw, n, om, oq, os);
    pose.backward(c.queue, K, scale, dx, dq, dw, n, dvm, dvq, dvs, grads);
    means = om.read(c.queue);
    quats = oq.read(c.queue);
    scales = os.read(c.queue);
    gx = grads.x.read(c.queue);
    gq = grads.q.read(c.queue);
    gs = grads.scales.read(c.queue);
    gw = grads.w.read(c.queue);
    return 0;
  });
  const auto want = ref::pose_forward(K, Ad, Qd, scale, to_double(x), to_double(q), to_double(s), to_double(w));
  c.compare.elementwise(means, want.means, ref::tol::kPoseMeans, "means");
  c.compare.elementwise(quats, want.quats, ref::tol::kPoseQuats, "quats");
  c.compare.elementwise(scales, want.scales, ref::tol::kPoseScales, "scales");
  const auto G = ref::pose_vjp(K, Ad, Qd, scale, to_double(x), to_double(q), to_double(s), to_double(w), to_double(vm),
                               to_double(vq), to_double(vs));
  c.compare.elementwise(gx, G.x, ref::tol::kPoseGrad, "v_x");
  c.compare.elementwise(gq, G.q, ref::tol::kPoseGrad, "v_q");
  c.compare.elementwise(gs, G.scales, ref::tol::kPoseScaleGrad, "v_scales");
  c.compare.elementwise(gw, G.w, ref::tol::kPoseGrad, "v_w");
  const ref::tol::Elementwise joint{ref::tol::kPoseJointGradAtolPerRootN * std::sqrt(static_cast<double>(n)),
                                    ref::tol::kPoseJointGradRtol};
  c.compare.elementwise(grads.A, G.A, joint, "v_A");
  c.compare.elementwise(grads.Q, G.Q, joint, "v_Q");
}

}  // namespace

void check_pose(CheckContext& c) {
  pose_case(c, 16, 65, 121);  // 16 joints (a hand), just past a work-group
  c.row.cases = "16 joints x 65 Gaussians";
  if (c.quick) return;
  pose_case(c, 1, 63, 104);  // an object: one rigid transform with a scale
  pose_case(c, 16, 5000, 5056);
  c.row.cases += "; 1 x 63; 16 x 5000";
}

void check_adam(CheckContext& c) {
  const size_t total = 200;
  const int steps = c.quick ? 3 : 6;
  std::mt19937 rng(1);
  const auto p = random_f(rng, total, -1.f, 1.f);
  std::vector<std::vector<float>> g;
  for (int it = 0; it < steps; ++it) g.push_back(random_f(rng, total, -1.f, 1.f));
  // Two groups of ragged sizes and a gap that no group owns, as in the kernel test.
  const std::vector<float> got = c.device([&] {
    ops::Adam adam(c.ctx, {{"means", 0, 37, 1.6e-4f}, {"mlp", 50, 133, 1e-2f}}, total);
    ocl::DeviceBuffer<float> dp(c.ctx, c.queue, p), dg(c.ctx, total);
    for (int it = 0; it < steps; ++it) {
      dg.write(c.queue, g[it]);
      adam.step(c.queue, dp, dg, it);
    }
    return dp.read(c.queue);
  });
  std::vector<double> pm(p.begin(), p.begin() + 37), pl(p.begin() + 50, p.begin() + 183);
  ref::AdamStateD sm, sl;
  for (int it = 0; it < steps; ++it) {
    ref::adam_step(pm, {g[it].begin(), g[it].begin() + 37}, sm, 1.6e-4, 0.9f, 0.999f, 1e-15);
    ref::adam_step(pl, {g[it].begin() + 50, g[it].begin() + 183}, sl, 1e-2, 0.9f, 0.999f, 1e-15);
  }
  c.compare.elementwise(std::span(got).subspan(0, 37), pm, {ref::tol::kAdamAtolSmallLr, 0.0}, "means (lr 1.6e-4)");
  c.compare.elementwise(std::span(got).subspan(50, 133), pl, {ref::tol::kAdamAtolLargeLr, 0.0}, "mlp (lr 1e-2)");
  // Parameters no group owns must not move.
  std::vector<double> untouched, want_untouched;
  for (size_t i : {37, 49, 183, 199}) {
    untouched.push_back(got[i]);
    want_untouched.push_back(p[i]);
  }
  const std::vector<float> uf(untouched.begin(), untouched.end());
  c.compare.elementwise(uf, want_untouched, {0.0, 0.0}, "ungrouped");
  c.row.cases = fmt::format("{} steps, 2 groups of 37 and 133", steps);
}

}  // namespace handsplat::selftest
