// The agent kernels (kernels/agent/{triplane,mlp,pose}.cl via include/handsplat/ops/agent/agent_ops.hpp)
// against the double references of host/ref/agent/, forward and backward, at small ragged sizes and at the
// realistic sizes (R = 256, C = 32, 96-128-128 layers, 16 joints); determinism of the reductions; the
// chain from the kernel's dL/dA_k to (Φ, θ, β, Γ) through HandJacobians against finite differences.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "handsplat/models/hand_model.hpp"
#include "handsplat/models/pose_transforms.hpp"
#include "handsplat/ops/agent/agent_ops.hpp"
#include "handsplat/ref/agent/agent_ref.hpp"
#include "handsplat/ref/tolerances.hpp"
#include "models/hand_test_util.hpp"
#include "support/cl_fixture.hpp"
#include "support/finite_diff.hpp"
#include "support/random_data.hpp"

namespace handsplat::test {
namespace {

using Vec = std::vector<double>;

std::vector<float> random_f(std::mt19937& rng, size_t n, float lo = -1.f, float hi = 1.f) {
  return uniform_vector<float>(rng, n, lo, hi);
}
Vec to_d(const std::vector<float>& v) { return Vec(v.begin(), v.end()); }

void expect_near(const std::vector<float>& got, const Vec& want, double atol, double rtol, const std::string& what) {
  ASSERT_EQ(got.size(), want.size()) << what;
  size_t bad = 0;
  for (size_t i = 0; i < got.size(); ++i) {
    ASSERT_TRUE(std::isfinite(got[i])) << what << "[" << i << "] = " << got[i];
    if (std::abs(got[i] - want[i]) > atol + rtol * std::abs(want[i]) && bad++ < 5)
      ADD_FAILURE() << what << "[" << i << "]: got " << got[i] << ", want " << want[i] << ", tol " << atol << " + "
                    << rtol << "·|want|";
  }
  EXPECT_EQ(bad, 0u) << what;
}

// Feature-major [F, n_pad] -> per-Gaussian rows [n, F].
Vec rows_of(const std::vector<float>& fm, size_t n, size_t F) {
  const size_t n_pad = ops::padded_count(n);
  Vec r(n * F);
  for (size_t g = 0; g < n; ++g)
    for (size_t f = 0; f < F; ++f) r[g * F + f] = fm[f * n_pad + g];
  return r;
}
std::vector<float> feature_major(const std::vector<float>& rows, size_t n, size_t F) {
  const size_t n_pad = ops::padded_count(n);
  std::vector<float> fm(F * n_pad, 0.f);
  for (size_t g = 0; g < n; ++g)
    for (size_t f = 0; f < F; ++f) fm[f * n_pad + g] = rows[g * F + f];
  return fm;
}

class AgentKernels : public ClTest {
 protected:
  template <class T>
  ocl::DeviceBuffer<T> up(const std::vector<T>& v) {
    ocl::DeviceBuffer<T> b(ctx_, v.size());
    b.write(queue_, v);
    return b;
  }

  // Triplane forward and backward vs the reference; points partly outside the box.
  void check_triplane(int R, int C, size_t n, unsigned seed, double tol) {
    std::mt19937 rng(seed);
    ref::TriplaneShape s;
    s.resolution = R;
    s.channels = C;
    s.lo = {-0.1, -0.05, 0.0};
    s.hi = {0.1, 0.05, 0.2};
    const auto planes = random_f(rng, s.plane_floats());
    std::vector<float> pts(n * 3);
    std::uniform_real_distribution<float> u(-0.05f, 1.05f);
    for (size_t g = 0; g < n; ++g)
      for (int a = 0; a < 3; ++a) {
        // Keep off texel lines: there the position derivative jumps, and float and double may pick
        // different sides. kTexelLineMargin (texels) is far above the float texel coordinate's error
        // (~2 ulp of R = 256, 6e-5 texels) and low enough to leave the samples near uniform.
        constexpr double kTexelLineMargin = 2e-3;
        double t = u(rng) * (R - 1);
        if (std::abs(t - std::round(t)) < kTexelLineMargin) t += 2 * kTexelLineMargin;
        pts[g * 3 + a] = static_cast<float>(s.lo[a] + t / (R - 1) * (s.hi[a] - s.lo[a]));
      }
    const size_t F = 3 * C;
    const auto v_rows = random_f(rng, n * F);
    ops::TriplaneSampler tp(ctx_, R, C, {-0.1f, -0.05f, 0.f}, {0.1f, 0.05f, 0.2f});
    auto d_planes = up(planes), d_pts = up(pts), d_v = up(feature_major(v_rows, n, F));
    ocl::DeviceBuffer<float> feats, v_planes, v_pts;
    tp.forward(queue_, d_planes, d_pts, n, feats);
    tp.backward(queue_, d_planes, d_pts, n, d_v, v_planes, v_pts);
    const auto want = ref::triplane_sample(s, to_d(planes), to_d(pts));
    const auto fm = feats.read(queue_);
    // The float texel coordinate p = (x − lo)(R − 1)/(hi − lo) is good to ~2 ulp of R, so the bilinear
    // fractions carry ~R·2⁻²³ absolute error, times plane differences up to 2 and a few rounding steps.
    const double frac_tol = std::max(tol, 8.0 * R * std::ldexp(1.0, -23));
    Vec vp, vx;
    ref::triplane_sample_vjp(s, to_d(planes), to_d(pts), to_d(v_rows), vp, vx);
    expect_near(v_planes.read(queue_), vp, frac_tol, tol, "v_planes");
    // Position gradients carry the 1/texel-size factor (up to ~1e3 per unit here) and sum 4C terms each
    // off by the fraction error: compare against the largest magnitude.
    double vmax = 0;
    for (double v : vx) vmax = std::max(vmax, std::abs(v));
    expect_near(v_pts.read(queue_), vx, frac_tol * vmax, tol, "v_points");
    const auto got_rows = rows_of(fm, n, F);
    std::vector<float> got_f(got_rows.begin(), got_rows.end());
    expect_near(got_f, want, frac_tol, tol, "feats");
    for (size_t f = 0; f < F; ++f)
      for (size_t g = n; g < ops::padded_count(n); ++g) ASSERT_EQ(fm[f * ops::padded_count(n) + g], 0.f) << "pad lane";
  }
};

TEST_F(AgentKernels, TriplaneSmallRagged) {
  for (size_t n : {1u, 15u, 17u, 63u, 65u}) check_triplane(4, 2, n, 10 + n, 1e-5);
}

TEST_F(AgentKernels, TriplaneRealisticSize) { check_triplane(256, 32, 3001, 42, 2e-5); }

TEST_F(AgentKernels, TriplaneBackwardIsDeterministic) {
  std::mt19937 rng(5);
  const int R = 8, C = 4;
  const size_t n = 2000;  // many Gaussians per texel
  ops::TriplaneSampler tp(ctx_, R, C, {0, 0, 0}, {1, 1, 1});
  auto d_planes = up(random_f(rng, 3ull * R * R * C)), d_pts = up(random_f(rng, n * 3, 0, 1));
  auto d_v = up(random_f(rng, 3 * C * ops::padded_count(n)));
  ocl::DeviceBuffer<float> a, b, pa, pb;
  tp.backward(queue_, d_planes, d_pts, n, d_v, a, pa);
  tp.backward(queue_, d_planes, d_pts, n, d_v, b, pb);
  EXPECT_EQ(a.read(queue_), b.read(queue_));
}

TEST_F(AgentKernels, TriplaneRejectsBadSizes) {
  EXPECT_THROW(ops::TriplaneSampler(ctx_, 1, 2, {0, 0, 0}, {1, 1, 1}), std::invalid_argument);
  EXPECT_THROW(ops::TriplaneSampler(ctx_, 4, 2, {0, 0, 0}, {1, 0, 1}), std::invalid_argument);
  ops::TriplaneSampler tp(ctx_, 4, 2, {0, 0, 0}, {1, 1, 1});
  ocl::DeviceBuffer<float> planes(ctx_, 10), pts(ctx_, 3), f;
  try {
    tp.forward(queue_, planes, pts, 1, f);
    FAIL() << "expected a throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("planes holds 10 floats, expected at least 96"), std::string::npos)
        << e.what();
  }
}

void check_dense(AgentKernels* self, ocl::Context& ctx, ocl::Queue& q, size_t n, int in, int out, bool gelu,
                 unsigned seed, double tol) {
  std::mt19937 rng(seed);
  const auto x = random_f(rng, n * in), W = random_f(rng, static_cast<size_t>(in) * out, -0.3f, 0.3f),
             b = random_f(rng, out), vy = random_f(rng, n * out);
  const size_t n_pad = ops::padded_count(n);
  ops::Dense layer(ctx, in, out, gelu);
  ocl::DeviceBuffer<float> dx(ctx, n_pad * in), dW(ctx, W.size()), db(ctx, b.size()), dvy(ctx, n_pad * out);
  dx.write(q, feature_major(x, n, in));
  dW.write(q, W);
  db.write(q, b);
  dvy.write(q, feature_major(vy, n, out));
  ocl::DeviceBuffer<float> z, y, vx, vW, vb;
  layer.forward(q, dx, dW, db, n_pad, z, y);
  layer.backward(q, dx, dW, z, dvy, n_pad, &vx, vW, vb);
  const auto want = ref::dense_forward(to_d(x), static_cast<int>(n), in, out, to_d(W), to_d(b), gelu);
  const auto yr = rows_of(y.read(q), n, out);
  expect_near(std::vector<float>(yr.begin(), yr.end()), want, tol, tol, "y");
  Vec rvx, rvW, rvb;
  ref::dense_vjp(to_d(x), static_cast<int>(n), in, out, to_d(W), to_d(b), gelu, to_d(vy), rvx, rvW, rvb);
  const auto vxr = rows_of(vx.read(q), n, in);
  expect_near(std::vector<float>(vxr.begin(), vxr.end()), rvx, tol, tol, "v_x");
  // v_W sums n products: float rounding grows like √n.
  const double sum_tol = tol * std::sqrt(static_cast<double>(n));
  expect_near(vW.read(q), rvW, sum_tol, tol, "v_W");
  expect_near(vb.read(q), rvb, sum_tol, tol, "v_b");
  (void)self;
}

TEST_F(AgentKernels, DenseSmallRagged) {
  for (size_t n : {1u, 17u, 40u})
    for (bool gelu : {false, true}) check_dense(this, ctx_, queue_, n, 5, 3, gelu, 20 + n, 1e-5);
}

TEST_F(AgentKernels, DenseRealisticSizes) {
  check_dense(this, ctx_, queue_, 2500, 96, 128, true, 31, 2e-5);   // geometry / deformation hidden
  check_dense(this, ctx_, queue_, 2500, 128, 16, false, 32, 2e-5);  // LBS head
  check_dense(this, ctx_, queue_, 2500, 96, 64, true, 33, 2e-5);    // appearance hidden
}

TEST_F(AgentKernels, DenseRejectsBadSizes) {
  EXPECT_THROW(ops::Dense(ctx_, 0, 3, true), std::invalid_argument);
  ops::Dense layer(ctx_, 4, 3, true);
  ocl::DeviceBuffer<float> x(ctx_, 16 * 4), W(ctx_, 12), b(ctx_, 3), z, y;
  EXPECT_THROW(layer.forward(queue_, x, W, b, 17, z, y), std::invalid_argument);
  EXPECT_THROW(layer.forward(queue_, x, W, b, 32, z, y), std::invalid_argument);
}

struct PoseCase {
  int K;
  std::vector<float> A, Q, x, q, s, w, vm, vq, vs;
  float scale;
};

PoseCase random_pose(int K, size_t n, unsigned seed) {
  std::mt19937 rng(seed);
  PoseCase c;
  c.K = K;
  c.scale = K == 1 ? 1.7f : 1.f;
  Vec A;
  for (int k = 0; k < K; ++k) {
    const Eigen::Vector3d phi = Eigen::Vector3d::Random() * 2.0, t = Eigen::Vector3d::Random() * 0.3;
    const auto a = models::rigid_transform(phi, t, c.scale);
    A.insert(A.end(), a.begin(), a.end());
  }
  const auto Q = models::joint_quats(K, A);
  c.A.assign(A.begin(), A.end());
  c.Q.assign(Q.begin(), Q.end());
  c.x = random_f(rng, n * 3, -0.1f, 0.1f);
  c.q = random_f(rng, n * 4);
  c.s = random_f(rng, n * 3, 0.001f, 0.01f);
  c.w = random_f(rng, n * K, 0.f, 1.f);
  for (size_t g = 0; g < n; ++g) {
    float sum = 0;
    for (int k = 0; k < K; ++k) sum += c.w[g * K + k];
    for (int k = 0; k < K; ++k) c.w[g * K + k] /= sum;
  }
  c.vm = random_f(rng, n * 3);
  c.vq = random_f(rng, n * 4);
  c.vs = random_f(rng, n * 3);
  return c;
}

TEST_F(AgentKernels, PoseMatchesReference) {
  ops::Pose pose(ctx_);
  for (auto [K, n] : {std::pair{16, 1ul}, {16, 65ul}, {1, 63ul}, {16, 5000ul}}) {
    const auto c = random_pose(K, n, 40 + K + static_cast<unsigned>(n));
    auto x = up(c.x), q = up(c.q), s = up(c.s), w = up(c.w), vm = up(c.vm), vq = up(c.vq), vs = up(c.vs);
    ocl::DeviceBuffer<float> means, quats, scales;
    pose.forward(queue_, K, c.A, c.Q, c.scale, x, q, s, w, n, means, quats, scales);
    ops::PoseGradBuffers g;
    pose.backward(queue_, K, c.scale, x, q, w, n, vm, vq, vs, g);
    const auto want = ref::pose_forward(K, to_d(c.A), to_d(c.Q), c.scale, to_d(c.x), to_d(c.q), to_d(c.s), to_d(c.w));
    const std::string what = "K=" + std::to_string(K) + " n=" + std::to_string(n) + " ";
    expect_near(means.read(queue_), want.means, ref::tol::kPoseMeans.atol, ref::tol::kPoseMeans.rtol, what + "means");
    expect_near(quats.read(queue_), want.quats, ref::tol::kPoseQuats.atol, ref::tol::kPoseQuats.rtol, what + "quats");
    expect_near(scales.read(queue_), want.scales, ref::tol::kPoseScales.atol, ref::tol::kPoseScales.rtol,
                what + "scales");
    const auto G = ref::pose_vjp(K, to_d(c.A), to_d(c.Q), c.scale, to_d(c.x), to_d(c.q), to_d(c.s), to_d(c.w),
                                 to_d(c.vm), to_d(c.vq), to_d(c.vs));
    expect_near(g.x.read(queue_), G.x, ref::tol::kPoseGrad.atol, ref::tol::kPoseGrad.rtol, what + "v_x");
    expect_near(g.q.read(queue_), G.q, ref::tol::kPoseGrad.atol, ref::tol::kPoseGrad.rtol, what + "v_q");
    expect_near(g.scales.read(queue_), G.scales, ref::tol::kPoseScaleGrad.atol, ref::tol::kPoseScaleGrad.rtol,
                what + "v_scales");
    expect_near(g.w.read(queue_), G.w, ref::tol::kPoseGrad.atol, ref::tol::kPoseGrad.rtol, what + "v_w");
    const double sum_tol = ref::tol::kPoseJointGradAtolPerRootN * std::sqrt(static_cast<double>(n));
    expect_near(g.A, G.A, sum_tol, ref::tol::kPoseJointGradRtol, what + "v_A");
    expect_near(g.Q, G.Q, sum_tol, ref::tol::kPoseJointGradRtol, what + "v_Q");
  }
}

TEST_F(AgentKernels, PoseRejectsBadSizes) {
  ops::Pose pose(ctx_);
  ocl::DeviceBuffer<float> b(ctx_, 64), m, qq, ss;
  try {
    pose.forward(queue_, 16, std::vector<float>(12), std::vector<float>(64), 1.f, b, b, b, b, 1, m, qq, ss);
    FAIL() << "expected a throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("A has 12 floats, expected K*12 = 192"), std::string::npos) << e.what();
  }
}

// Posing a hand's Gaussians by the model's A_k (LBS with the template weights reproduces the model's
// vertices when the Gaussians sit on the rest vertices and pose correctives are off), then the kernel's
// dL/dA_k, dL/dQ_k folded and chained through HandJacobians against the reference's chained the same
// way, and that against finite differences in (Φ, θ, β, Γ).
// The chained gradient from the kernel's dL/dA_k, dL/dQ_k against the same chain from ref::pose_vjp's,
// relative to 1 + |want|: 30 Gaussians' float terms per joint, 6e-8 measured, so 1e-6 leaves a factor
// of about fifteen.
constexpr double kChainKernelVsRef = 1e-6;
// The reference's chained gradient against central differences of the double reference, step 1e-6:
// truncation and rounding near 1e-9 for a loss of order 10 (1.4e-9 measured).
constexpr double kChainRefVsFd = 1e-7;
TEST_F(AgentKernels, HandChainMatchesFiniteDifferences) {
  auto data = random_hand_data(30, 7);
  data.posedirs.setZero();
  const models::HandModel model(data);
  std::mt19937 rng(9);
  const auto p = random_params(rng, 0.4);
  const size_t n = 30;
  std::vector<float> w(n * 16), x(n * 3), qg(n * 4), s(n * 3, 0.01f);
  // Rest-pose vertices with β: v_shaped.
  models::HandJacobians jac;
  const auto out = model.forward_with_jacobians(p, jac);
  for (size_t g = 0; g < n; ++g) {
    for (int k = 0; k < 16; ++k) w[g * 16 + k] = static_cast<float>(data.weights(g, k));
    for (int c = 0; c < 3; ++c) x[g * 3 + c] = static_cast<float>(out.v_shaped(g, c));
    qg[g * 4] = 1.f;
  }
  auto transforms_of = [&](const models::HandParams& pp) {
    const auto o = model.forward(pp);
    return Vec(o.transforms.data(), o.transforms.data() + 16 * 12);
  };
  const Vec A = transforms_of(p);
  const Vec Q = models::joint_quats(16, A);
  const std::vector<float> Af(A.begin(), A.end()), Qf(Q.begin(), Q.end());
  auto dx = up(x), dq = up(qg), ds = up(s), dw = up(w);
  ocl::DeviceBuffer<float> means, quats, scales;
  ops::Pose pose(ctx_);
  pose.forward(queue_, 16, Af, Qf, 1.f, dx, dq, ds, dw, n, means, quats, scales);
  const auto m = means.read(queue_);
  for (size_t g = 0; g < n; ++g)
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(m[g * 3 + c], out.vertices(g, c), 2e-6) << "vertex " << g;
  // Loss L = vm·means + vq·quats.
  const auto vm = random_f(rng, n * 3), vq = random_f(rng, n * 4);
  auto dvm = up(vm), dvq = up(vq), dvs = up(std::vector<float>(n * 3, 0.f));
  ops::PoseGradBuffers g;
  pose.backward(queue_, 16, 1.f, dx, dq, dw, n, dvm, dvq, dvs, g);
  // The same chain from the kernel's dL/dA_k, dL/dQ_k and from the reference's (ref::pose_vjp).
  auto chain = [&](const Vec& v_A, const Vec& v_Q) {
    Vec vA = v_A;
    models::fold_quat_grads(16, A, Q, v_Q, vA);
    Eigen::Matrix<double, 16, 12, Eigen::RowMajor> gA;
    for (int i = 0; i < 16 * 12; ++i) gA.data()[i] = vA[i];
    return jac.vjp(Eigen::Matrix<double, 21, 3, Eigen::RowMajor>::Zero(), gA);
  };
  const auto grad = chain(Vec(g.A.begin(), g.A.end()), Vec(g.Q.begin(), g.Q.end()));
  const auto G = ref::pose_vjp(16, A, Q, 1.0, to_d(x), to_d(qg), to_d(s), to_d(w), to_d(vm), to_d(vq), Vec(n * 3, 0.0));
  const auto grad_ref = chain(G.A, G.Q);
  // The Gaussians are fixed in the rest space (x held at v_shaped(β0)), so L depends on params only via A_k.
  auto loss = [&](const Eigen::Matrix<double, models::kNumParams, 1>& v) {
    const auto pp = models::HandParams::from_vector(v);
    const Vec Ap = transforms_of(pp);
    Vec Qp = models::joint_quats(16, Ap);
    const auto o = ref::pose_forward(16, Ap, Qp, 1.0, to_d(x), to_d(qg), to_d(s), to_d(w));
    double L = 0;
    for (size_t i = 0; i < n * 3; ++i) L += vm[i] * o.means[i];
    for (size_t i = 0; i < n * 4; ++i) L += vq[i] * o.quats[i];
    return L;
  };
  auto v0 = p.to_vector();
  for (int i = 0; i < models::kNumParams; ++i) {
    auto vp = v0, vmn = v0;
    vp[i] += 1e-6;
    vmn[i] -= 1e-6;
    const double fd = (loss(vp) - loss(vmn)) / 2e-6;
    ASSERT_TRUE(std::isfinite(grad[i])) << "param " << i;
    EXPECT_NEAR(grad[i], grad_ref[i], kChainKernelVsRef * (1 + std::abs(grad_ref[i])))
        << "param " << i << " kernel vs reference";
    EXPECT_NEAR(grad_ref[i], fd, kChainRefVsFd * (1 + std::abs(fd))) << "param " << i << " reference vs differences";
  }
}

TEST_F(AgentKernels, HeadsMatchReference) {
  ops::Heads heads(ctx_);
  for (size_t n : {1ul, 33ul}) {
    std::mt19937 rng(60 + static_cast<unsigned>(n));
    const size_t n_pad = ops::padded_count(n);
    const int K = 16;
    const float tau = 0.5f;
    const auto raw = random_f(rng, n * K, -3, 3), prior = random_f(rng, n * K, -2, 0), v = random_f(rng, n * K);
    auto d_raw = up(feature_major(raw, n, K)), d_prior = up(prior), d_v = up(v);
    ocl::DeviceBuffer<float> out, v_raw;
    heads.softmax(queue_, d_raw, d_prior, n, K, tau, out);
    heads.softmax_backward(queue_, d_raw, d_prior, n, K, tau, d_v, v_raw);
    expect_near(out.read(queue_), ref::softmax_forward(static_cast<int>(n), K, to_d(raw), to_d(prior), tau), 1e-6, 1e-5,
                "softmax");
    Vec want;
    ref::softmax_vjp(static_cast<int>(n), K, to_d(raw), to_d(prior), tau, to_d(v), want);
    const auto vr = v_raw.read(queue_);
    const auto vrr = rows_of(vr, n, K);
    expect_near(std::vector<float>(vrr.begin(), vrr.end()), want, 1e-6, 1e-5, "softmax v_raw");
    for (int k = 0; k < K; ++k)
      for (size_t g = n; g < n_pad; ++g) ASSERT_EQ(vr[k * n_pad + g], 0.f) << "pad lane";
    const auto raw3 = random_f(rng, n * 3, -4, 4), v3 = random_f(rng, n * 3);
    auto d_raw3 = up(feature_major(raw3, n, 3)), d_v3 = up(v3);
    heads.sigmoid(queue_, d_raw3, n, 3, out);
    heads.sigmoid_backward(queue_, d_raw3, n, 3, d_v3, v_raw);
    expect_near(out.read(queue_), ref::sigmoid_forward(to_d(raw3)), 1e-6, 1e-5, "sigmoid");
    Vec want3;
    ref::sigmoid_vjp(to_d(raw3), to_d(v3), want3);
    const auto v3r = rows_of(v_raw.read(queue_), n, 3);
    expect_near(std::vector<float>(v3r.begin(), v3r.end()), want3, 1e-6, 1e-5, "sigmoid v_raw");
  }
  ocl::DeviceBuffer<float> b(ctx_, 64), o;
  EXPECT_THROW(heads.softmax(queue_, b, b, 1, 16, 0.f, o), std::invalid_argument);
}

// The explicit per-Gaussian scale and opacity (objects' 3DGS parameters) against the reference, and the
// reference's vjp against central differences.
TEST_F(AgentKernels, ExplicitHeadMatchesReference) {
  ops::Heads heads(ctx_);
  for (size_t n : {1ul, 63ul, 65ul, 1000ul}) {
    std::mt19937 rng(90 + static_cast<unsigned>(n));
    const auto s0 = random_f(rng, n * 3, 1e-3f, 2e-2f), ls = random_f(rng, n, -1, 1), logit = random_f(rng, n, -4, 4);
    const auto v_s = random_f(rng, n * 3, -100, 100), v_o = random_f(rng, n);
    auto d_s0 = up(s0), d_ls = up(ls), d_logit = up(logit), d_vs = up(v_s), d_vo = up(v_o);
    ocl::DeviceBuffer<float> s, o, v_ls, v_logit;
    heads.explicit_gaussians(queue_, d_s0, d_ls, d_logit, n, s, o);
    heads.explicit_gaussians_backward(queue_, d_s0, d_ls, d_logit, n, d_vs, d_vo, v_ls, v_logit);
    Vec ws, wo, wvl, wvo;
    ref::explicit_forward(to_d(s0), to_d(ls), to_d(logit), ws, wo);
    ref::explicit_vjp(to_d(s0), to_d(ls), to_d(logit), to_d(v_s), to_d(v_o), wvl, wvo);
    expect_near(s.read(queue_), ws, 1e-9, 1e-5, "explicit scales");
    expect_near(o.read(queue_), wo, 1e-6, 1e-5, "explicit opacity");
    expect_near(v_ls.read(queue_), wvl, 1e-6, 1e-4, "explicit v_log_scales");
    expect_near(v_logit.read(queue_), wvo, 1e-7, 1e-5, "explicit v_logits");
    if (n != 1) continue;
    // L = Σ v_s · s + Σ v_o · o, in double.
    auto loss = [&](double l, double z) {
      Vec a, b;
      ref::explicit_forward(to_d(s0), {l}, {z}, a, b);
      double L = 0;
      for (int c = 0; c < 3; ++c) L += v_s[c] * a[c];
      return L + v_o[0] * b[0];
    };
    const double h = 1e-6;
    EXPECT_NEAR(wvl[0], (loss(ls[0] + h, logit[0]) - loss(ls[0] - h, logit[0])) / (2 * h),
                1e-6 * (1 + std::abs(wvl[0])));
    EXPECT_NEAR(wvo[0], (loss(ls[0], logit[0] + h) - loss(ls[0], logit[0] - h)) / (2 * h),
                1e-6 * (1 + std::abs(wvo[0])));
  }
  ocl::DeviceBuffer<float> b(ctx_, 2), o, s;
  EXPECT_THROW(heads.explicit_gaussians(queue_, b, b, b, 1, s, o), std::invalid_argument);
}

}  // namespace
}  // namespace handsplat::test
