// The agent references (host/ref/agent/agent_ref.cpp) against hand-computed values and their vjps against
// central finite differences of a random linear loss: triplane sampling, dense layers with GELU, sigmoid and
// softmax heads and posing. The quaternion fold into A_k and the rigid placement chain are
// models/pose_transforms.hpp, checked in tests/models/test_pose_transforms.cpp.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <functional>
#include <random>

#include "handsplat/ref/agent/agent_ref.hpp"
#include "support/finite_diff.hpp"
#include "support/random_data.hpp"

namespace handsplat::ref {
namespace {

using Vec = std::vector<double>;

Vec random_vec(std::mt19937& rng, size_t n, double lo = -1, double hi = 1) {
  return test::uniform_vector<double>(rng, n, lo, hi);
}
using test::dot;

// The vjps here are exact up to rounding: step 1e-6 leaves truncation ~1e-12 and rounding ~1e-10 on
// O(1) losses, so 1e-6 relative plus absolute has room without hiding a wrong term.
void expect_fd(const test::ScalarFn& f, const Vec& x, const Vec& g, const std::string& what, double h = 1e-6,
               double tol = 1e-6) {
  test::expect_matches_finite_differences(f, x, g, {h, tol, tol}, what);
}

TEST(AgentReference, TriplaneHandValues) {
  TriplaneShape s;
  s.resolution = 3;
  s.channels = 1;
  s.lo = {0, 0, 0};
  s.hi = {2, 2, 2};  // texel spacing 1 per unit
  Vec planes(s.plane_floats());
  for (size_t i = 0; i < planes.size(); ++i) planes[i] = static_cast<double>(i);  // plane p texel (r, c) = 9p + 3r + c
  const auto f = triplane_sample(s, planes, {0.5, 1.25, 2.0});
  ASSERT_EQ(f.size(), 3u);
  EXPECT_NEAR(f[0], 0.5 + 3 * 1.25, 1e-12);       // xy: column x = 0.5, row y = 1.25
  EXPECT_NEAR(f[1], 9 + 0.5 + 3 * 2.0, 1e-12);    // xz: z = 2 is the last row
  EXPECT_NEAR(f[2], 18 + 1.25 + 3 * 2.0, 1e-12);  // yz
  // Outside the box: clamped to the border texels.
  const auto g = triplane_sample(s, planes, {-5, 7, 1});
  EXPECT_NEAR(g[0], 0 + 3 * 2, 1e-12);
}

TEST(AgentReference, TriplaneGradientsMatchFiniteDifferences) {
  std::mt19937 rng(3);
  TriplaneShape s;
  s.resolution = 4;
  s.channels = 2;
  s.lo = {-1, -0.5, 0};
  s.hi = {1, 0.5, 2};
  const Vec planes = random_vec(rng, s.plane_floats());
  Vec pts = random_vec(rng, 5 * 3, -0.45, 0.45);
  for (size_t g = 0; g < 5; ++g) pts[g * 3 + 2] += 1.0;
  pts[12] = 3.0;  // one coordinate outside: its position gradient is 0
  const Vec v = random_vec(rng, 5 * 6);
  Vec vp, vx;
  triplane_sample_vjp(s, planes, pts, v, vp, vx);
  expect_fd([&](const Vec& p) { return dot(v, triplane_sample(s, p, pts)); }, planes, vp, "v_planes");
  expect_fd([&](const Vec& x) { return dot(v, triplane_sample(s, planes, x)); }, pts, vx, "v_points");
  EXPECT_EQ(vx[12], 0.0);
}

TEST(AgentReference, GeluValues) {
  EXPECT_NEAR(gelu(0), 0, 1e-15);
  EXPECT_NEAR(gelu(1), 0.8411919906082768, 1e-12);  // tanh form
  EXPECT_NEAR(gelu(-3), -0.0036373920817729943, 1e-12);
  for (double z : {-2.5, -0.3, 0.0, 0.7, 3.0})
    EXPECT_NEAR(gelu_grad(z), (gelu(z + 1e-6) - gelu(z - 1e-6)) / 2e-6, 1e-8);
}

TEST(AgentReference, DenseGradientsMatchFiniteDifferences) {
  std::mt19937 rng(4);
  const int n = 3, in = 4, out = 5;
  for (bool act : {false, true}) {
    const Vec x = random_vec(rng, n * in), W = random_vec(rng, out * in), b = random_vec(rng, out);
    const Vec v = random_vec(rng, n * out);
    Vec vx, vW, vb;
    dense_vjp(x, n, in, out, W, b, act, v, vx, vW, vb);
    expect_fd([&](const Vec& p) { return dot(v, dense_forward(p, n, in, out, W, b, act)); }, x, vx, "v_x");
    expect_fd([&](const Vec& p) { return dot(v, dense_forward(x, n, in, out, p, b, act)); }, W, vW, "v_W");
    expect_fd([&](const Vec& p) { return dot(v, dense_forward(x, n, in, out, W, p, act)); }, b, vb, "v_b");
  }
}

TEST(AgentReference, HeadsMatchFiniteDifferences) {
  std::mt19937 rng(5);
  const int n = 2, K = 4;
  const Vec raw = random_vec(rng, n * K, -2, 2), prior = random_vec(rng, n * K), v = random_vec(rng, n * K);
  Vec vr;
  sigmoid_vjp(raw, v, vr);
  expect_fd([&](const Vec& p) { return dot(v, sigmoid_forward(p)); }, raw, vr, "sigmoid");
  for (double tau : {1.0, 0.3}) {
    Vec vs;
    softmax_vjp(n, K, raw, prior, tau, v, vs);
    expect_fd([&](const Vec& p) { return dot(v, softmax_forward(n, K, p, prior, tau)); }, raw, vs, "softmax");
  }
  const auto w = softmax_forward(1, 3, {0, 0, 0}, {std::log(0.2), std::log(0.3), std::log(0.5)}, 1.0);
  EXPECT_NEAR(w[0], 0.2, 1e-12);
  EXPECT_NEAR(w[2], 0.5, 1e-12);
}

double pose_loss(int K, const Vec& A, const Vec& Q, double s, const Vec& x, const Vec& q, const Vec& sc, const Vec& w,
                 const Vec& vm, const Vec& vq, const Vec& vs) {
  const auto o = pose_forward(K, A, Q, s, x, q, sc, w);
  return dot(vm, o.means) + dot(vq, o.quats) + dot(vs, o.scales);
}

TEST(AgentReference, PoseGradientsMatchFiniteDifferences) {
  std::mt19937 rng(6);
  const int K = 3, n = 4;
  const double s = 1.3;
  const Vec A = random_vec(rng, K * 12), Q = random_vec(rng, K * 4), x = random_vec(rng, n * 3);
  const Vec q = random_vec(rng, n * 4), sc = random_vec(rng, n * 3, 0.1, 1), w = random_vec(rng, n * K, 0, 1);
  const Vec vm = random_vec(rng, n * 3), vq = random_vec(rng, n * 4), vs = random_vec(rng, n * 3);
  const auto G = pose_vjp(K, A, Q, s, x, q, sc, w, vm, vq, vs);
  expect_fd([&](const Vec& p) { return pose_loss(K, p, Q, s, x, q, sc, w, vm, vq, vs); }, A, G.A, "v_A");
  expect_fd([&](const Vec& p) { return pose_loss(K, A, p, s, x, q, sc, w, vm, vq, vs); }, Q, G.Q, "v_Q");
  expect_fd([&](const Vec& p) { return pose_loss(K, A, Q, s, p, q, sc, w, vm, vq, vs); }, x, G.x, "v_x");
  expect_fd([&](const Vec& p) { return pose_loss(K, A, Q, s, x, p, sc, w, vm, vq, vs); }, q, G.q, "v_q");
  expect_fd([&](const Vec& p) { return pose_loss(K, A, Q, s, x, q, p, w, vm, vq, vs); }, sc, G.scales, "v_scales");
  expect_fd([&](const Vec& p) { return pose_loss(K, A, Q, s, x, q, sc, p, vm, vq, vs); }, w, G.w, "v_w");
}

TEST(AgentReference, IdentityPoseIsIdentity) {
  const Vec A = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0}, Q = {1, 0, 0, 0};
  const auto o = pose_forward(1, A, Q, 1.0, {0.1, 0.2, 0.3}, {0.5, 0.5, 0.5, 0.5}, {1, 2, 3}, {1});
  EXPECT_EQ(o.means, (Vec{0.1, 0.2, 0.3}));
  EXPECT_EQ(o.quats, (Vec{0.5, 0.5, 0.5, 0.5}));
}

}  // namespace
}  // namespace handsplat::ref
