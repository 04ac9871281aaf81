// The double-precision loss references (host/ref/loss/) against central finite differences and
// hand-computed values, and the Adam reference against its closed-form first step.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <random>

#include "handsplat/ref/loss/losses.hpp"
#include "handsplat/ref/optim/adam.hpp"
#include "support/finite_diff.hpp"
#include "support/random_data.hpp"

namespace handsplat::ref {
namespace {

std::vector<double> uniform(size_t n, unsigned seed, double lo = 0.0, double hi = 1.0) {
  return test::uniform_vector<double>(seed, n, lo, hi);
}

std::vector<double> binary_mask(size_t n, unsigned seed, double p) {
  std::mt19937 rng(seed);
  std::bernoulli_distribution b(p);
  std::vector<double> v(n);
  for (auto& x : v) x = b(rng) ? 1.0 : 0.0;
  return v;
}

TEST(LossReference, GaussianWindowIsNormalisedAndSymmetric) {
  const auto g = gaussian_window(11, 1.5);
  double s = 0;
  for (double v : g) s += v;
  EXPECT_NEAR(s, 1.0, 1e-15);
  for (int i = 0; i < 11; ++i) EXPECT_DOUBLE_EQ(g[i], g[10 - i]);
  EXPECT_NEAR(g[5] / g[4], std::exp(1.0 / (2 * 2.25)), 1e-12);
}

TEST(LossReference, SsimOfIdenticalImagesIsZeroLoss) {
  const int C = 2, H = 9, W = 13;
  const auto x = uniform(C * H * W, 1);
  const auto r = ssim_loss(x, x, std::vector<double>(H * W, 1.0), C, H, W);
  EXPECT_NEAR(r.value, 0.0, 1e-12);
  for (double g : r.grad) EXPECT_NEAR(g, 0.0, 1e-9);  // SSIM is maximal at pred = gt
}

TEST(LossReference, SsimOfConstantImagesMatchesLuminanceFormula) {
  // Constant images a, b with a full window (zero padding shrinks μ near edges, so check the centre
  // pixel of a 1x1 mask): with W the window mass inside, μx = a W, σ² = a² W − a² W² etc.
  const int H = 11, W = 11;
  const double a = 0.3, b = 0.7, c1 = 1e-4, c2 = 9e-4;
  std::vector<double> x(H * W, a), y(H * W, b), m(H * W, 0.0);
  m[5 * W + 5] = 1.0;
  const auto r = ssim_loss(x, y, m, 1, H, W, c1, c2);
  const double mx = a, my = b;  // the centre pixel sees the whole window (mass 1)
  const double s = (2 * mx * my + c1) * c2 / ((mx * mx + my * my + c1) * c2);
  EXPECT_NEAR(r.value, 1.0 - s, 1e-12);
}

TEST(LossReference, SsimEmptyMaskIsZero) {
  const int C = 3, H = 5, W = 7;
  const auto r = ssim_loss(uniform(C * H * W, 2), uniform(C * H * W, 3), std::vector<double>(H * W, 0.0), C, H, W);
  EXPECT_EQ(r.value, 0.0);
  for (double g : r.grad) EXPECT_EQ(g, 0.0);
}

TEST(LossReference, SsimGradientMatchesFiniteDifferences) {
  for (auto [C, H, W] : {std::tuple{1, 9, 13}, std::tuple{2, 6, 17}}) {
    const size_t P = static_cast<size_t>(H) * W;
    const auto x = uniform(C * P, 4), y = uniform(C * P, 5), m = binary_mask(P, 6, 0.6);
    const auto r = ssim_loss(x, y, m, C, H, W);
    test::expect_matches_finite_differences(
        [&](const std::vector<double>& xx) { return ssim_loss(xx, y, m, C, H, W).value; }, x, r.grad,
        {1e-6, 1e-8, 1e-5}, "ssim grad");
  }
}

TEST(LossReference, MaskLossHandValues) {
  // One channel, 2 pixels: pixel 0 in the agent's mask, pixel 1 background.
  const std::vector<double> pred{0.5, 0.25}, gt{0.25, 1.0}, m{1, 0}, u{1, 0};
  const auto l1 = mask_loss(pred, gt, m, u, 1, 1, 2, false, 1.3, 10.0);
  EXPECT_DOUBLE_EQ(l1.in_mask, 0.25 / 2);
  EXPECT_DOUBLE_EQ(l1.background, 0.25 / 2);
  EXPECT_DOUBLE_EQ(l1.total, 1.3 * 0.125 + 10 * 0.125);
  EXPECT_DOUBLE_EQ(l1.grad[0], 1.3 / 2);
  EXPECT_DOUBLE_EQ(l1.grad[1], 10.0 / 2);
  const auto l2 = mask_loss(pred, gt, m, u, 1, 1, 2, true, 1.0, 0.0);
  EXPECT_DOUBLE_EQ(l2.in_mask, 0.0625 / 2);
  EXPECT_DOUBLE_EQ(l2.grad[0], 2 * 0.25 / 2);
}

TEST(LossReference, MaskLossGradientMatchesFiniteDifferences) {
  const int C = 3, H = 5, W = 7;
  const size_t P = H * W;
  auto x = uniform(C * P, 7), y = uniform(C * P, 8);
  for (size_t i = 0; i < x.size(); ++i)  // keep away from the L1 kink
    if (std::abs(x[i] - y[i]) < 1e-3) x[i] += 0.01;
  const auto m = binary_mask(P, 9, 0.4), u = binary_mask(P, 10, 0.7);
  for (bool l2 : {false, true}) {
    const auto r = mask_loss(x, y, m, u, C, H, W, l2, 1.3, 10.0);
    test::expect_matches_finite_differences(
        [&](const std::vector<double>& xx) { return mask_loss(xx, y, m, u, C, H, W, l2, 1.3, 10.0).total; }, x, r.grad,
        {1e-7, 1e-8, 1e-6}, l2 ? "mask L2 grad" : "mask L1 grad");
  }
}

TEST(LossReference, MaskLossOverAColourAndPerAreaHandValues) {
  // Two channels, 2 pixels: pixel 0 in the mask, pixel 1 background; composited over b = (0.5, 0.75).
  // Background term: |0.25 − 0.5| + |1.0 − 0.75| over one background pixel; in-mask |0.5 − 0.25| + |0 − 0.5|.
  const std::vector<double> pred{0.5, 0.25, 0.0, 1.0}, gt{0.25, 0.0, 0.5, 0.0}, m{1, 0}, u{1, 0}, b{0.5, 0.75};
  const auto r = mask_loss(pred, gt, m, u, 2, 1, 2, false, 1.3, 10.0, 1.0 / 1, 1.0 / 1, b);
  EXPECT_DOUBLE_EQ(r.in_mask, 0.75);
  EXPECT_DOUBLE_EQ(r.background, 0.5);
  EXPECT_DOUBLE_EQ(r.total, 1.3 * 0.75 + 10 * 0.5);
  EXPECT_DOUBLE_EQ(r.grad[0], 1.3);    // pred above gt
  EXPECT_DOUBLE_EQ(r.grad[1], -10.0);  // background pixel below b_0
  EXPECT_DOUBLE_EQ(r.grad[2], -1.3);
  EXPECT_DOUBLE_EQ(r.grad[3], 10.0);
  const auto c = mask_composite(pred, m, 2, b);
  EXPECT_EQ(c, (std::vector<double>{0.5, 0.5, 0.0, 0.75}));
}

TEST(LossReference, MaskLossOverAColourMatchesFiniteDifferences) {
  const int C = 3, H = 5, W = 7;
  const size_t P = H * W;
  const std::vector<double> b{0.3, 0.6, 0.9};
  auto x = uniform(C * P, 17), y = uniform(C * P, 18);
  for (size_t i = 0; i < x.size(); ++i)  // keep away from both L1 kinks
    while (std::abs(x[i] - y[i]) < 1e-3 || std::abs(x[i] - b[i / P]) < 1e-3) x[i] += 0.01;
  const auto m = binary_mask(P, 19, 0.4), u = binary_mask(P, 20, 0.7);
  double area = 0, bg = 0;
  for (size_t p = 0; p < P; ++p) area += m[p], bg += 1 - u[p];
  const auto f = [&](const std::vector<double>& xx) {
    return mask_loss(xx, y, m, u, C, H, W, false, 1.3, 10.0, 1 / area, 1 / bg, b);
  };
  test::expect_matches_finite_differences([&](const std::vector<double>& xx) { return f(xx).total; }, x, f(x).grad,
                                          {1e-7, 1e-8, 1e-6}, "mask-over-colour grad");
}

TEST(LossReference, LbsLossGradientMatchesFiniteDifferences) {
  const auto w = uniform(3 * 16, 11), t = uniform(3 * 16, 12);
  const auto r = lbs_loss(w, t);
  double want = 0;
  for (size_t i = 0; i < w.size(); ++i) want += (w[i] - t[i]) * (w[i] - t[i]);
  EXPECT_NEAR(r.value, want / 48, 1e-15);
  test::expect_matches_finite_differences([&](const std::vector<double>& ww) { return lbs_loss(ww, t).value; }, w,
                                          r.grad, {1e-6, 1e-10, 1e-6}, "lbs grad");
}

TEST(LossReference, ColorLossHandValueAndGradient) {
  // Three single-channel colours 0, 1, 5: mean 2, deviations 2, 1, 3 -> mean 2.
  const auto r = color_loss({0, 1, 5}, 1);
  EXPECT_DOUBLE_EQ(r.value, 2.0);
  // signs -1, -1, +1, mean sign -1/3: grad_j = (sign_j + 1/3) / 3.
  EXPECT_NEAR(r.grad[0], (-1 + 1.0 / 3) / 3, 1e-15);
  EXPECT_NEAR(r.grad[2], (1 + 1.0 / 3) / 3, 1e-15);
  const auto c = uniform(7 * 3, 13);
  const auto g = color_loss(c, 3);
  test::expect_matches_finite_differences([&](const std::vector<double>& cc) { return color_loss(cc, 3).value; }, c,
                                          g.grad, {1e-7, 1e-8, 1e-6}, "color grad");
}

TEST(LossReference, ScaleLossGradientMatchesFiniteDifferences) {
  const auto s = uniform(5 * 3, 14, 0.001, 0.05);
  const auto r = scale_loss(s);
  test::expect_matches_finite_differences([&](const std::vector<double>& ss) { return scale_loss(ss).value; }, s,
                                          r.grad, {1e-7, 1e-10, 1e-6}, "scale grad");
}

TEST(AdamReference, FirstStepIsLearningRateTimesSign) {
  // With zero moments, step 1 gives m̂ = g and v̂ = g², so the update is lr·g/(|g| + eps).
  std::vector<double> p{1.0, -2.0, 0.5}, g{0.3, -4.0, 0.0};
  AdamStateD s;
  adam_step(p, g, s, 0.1);
  EXPECT_NEAR(p[0], 1.0 - 0.1, 1e-12);
  EXPECT_NEAR(p[1], -2.0 + 0.1, 1e-12);
  EXPECT_DOUBLE_EQ(p[2], 0.5);
  EXPECT_EQ(s.step, 1);
  // Step 2 with the same gradient: m̂ = g, v̂ = g² again, so the same update.
  adam_step(p, g, s, 0.1);
  EXPECT_NEAR(p[0], 1.0 - 0.2, 1e-12);
}

}  // namespace
}  // namespace handsplat::ref
