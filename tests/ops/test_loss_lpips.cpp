// LPIPS-VGG: the double reference (ref/nn/vgg.hpp) against central finite differences and adjoint
// identities on tiny networks, and the device LPIPS (ops/loss/lpips.hpp) against the reference in
// forward and backward, on reduced-width VGGs (random fixed-seed weights) and once at full VGG16
// widths; odd sizes where max-pool floors, one-pixel images whose deeper blocks are empty.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "handsplat/ops/loss/lpips.hpp"
#include "handsplat/ref/nn/vgg.hpp"
#include "handsplat/ref/tolerances.hpp"
#include "support/cl_fixture.hpp"
#include "support/finite_diff.hpp"
#include "support/random_data.hpp"

namespace handsplat {
namespace {

namespace rn = ref::nn;

std::vector<double> random_image(size_t n, uint32_t seed) {
  auto v = test::uniform_vector<double>(seed, n, 0.0, 1.0);
  for (auto& x : v) x = static_cast<float>(x);  // float-representable: the device sees the same image
  return v;
}

rn::VggConfig tiny_config() {
  rn::VggConfig c;
  c.blocks = {{2, 3}, {4}, {3, 2}};
  return c;
}

rn::VggConfig reduced_vgg() {
  rn::VggConfig c;
  c.blocks = {{8, 8}, {12, 12}, {16, 16, 16}, {16, 16, 16}, {24, 24, 24}};
  return c;
}

TEST(LpipsReference, ConvBackwardIsTheAdjoint) {
  // <conv(x) - bias, g> = <x, conv_backward(g)> for a linear map and its transpose.
  rn::LpipsWeights w = rn::random_lpips_weights(tiny_config(), 3);
  rn::ConvParams p = w.convs[1];  // 2 -> 3 channels
  std::fill(p.bias.begin(), p.bias.end(), 0.f);
  const int h = 5, wd = 7;
  const auto x = random_image(2 * h * wd, 1), g = random_image(3 * h * wd, 2);
  const auto y = rn::conv3x3_forward(x, h, wd, p, false);
  const auto vx = rn::conv3x3_backward_input(g, h, wd, p);
  double a = 0.0, b = 0.0;
  for (size_t i = 0; i < y.size(); ++i) a += y[i] * g[i];
  for (size_t i = 0; i < x.size(); ++i) b += x[i] * vx[i];
  EXPECT_NEAR(a, b, 1e-12 * std::abs(a) + 1e-12);
}

TEST(LpipsReference, ConvHandComputedCentreAndCorner) {
  rn::ConvParams p;
  p.cin = 1;
  p.cout = 1;
  p.weight = {1, 2, 3, 4, 5, 6, 7, 8, 9};
  p.bias = {0.5f};
  const std::vector<double> x = {1, 2, 3, 4};  // 2x2
  const auto y = rn::conv3x3_forward(x, 2, 2, p, false);
  // Output (0,0) sees taps (1,1)=5 on x00, (1,2)=6 on x01, (2,1)=8 on x10, (2,2)=9 on x11.
  EXPECT_DOUBLE_EQ(y[0], 0.5 + 5 * 1 + 6 * 2 + 8 * 3 + 9 * 4);
  EXPECT_DOUBLE_EQ(y[3], 0.5 + 1 * 1 + 2 * 2 + 4 * 3 + 5 * 4);
}

TEST(LpipsReference, LayerDistanceHandComputed) {
  // One pixel, two channels: f0 = (3, 4) -> u0 = (0.6, 0.8); f1 = (1, 0) -> u1 = (1, 0).
  const double d = rn::lpips_layer_forward({3, 4}, {1, 0}, {2.f, 0.5f}, 2, 1, 1);
  EXPECT_NEAR(d, 2 * 0.16 + 0.5 * 0.64, 1e-9);
  EXPECT_EQ(rn::lpips_layer_forward({}, {}, {1.f}, 1, 0, 3), 0.0);  // empty layer
}

void expect_grad_close(const std::vector<double>& got, const std::vector<double>& want, double atol, double rtol,
                       const char* name) {
  ASSERT_EQ(got.size(), want.size());
  int bad = 0;
  for (size_t i = 0; i < got.size() && bad < 5; ++i) {
    const double tol = atol + rtol * std::abs(want[i]);
    if (!std::isfinite(got[i]) || std::abs(got[i] - want[i]) > tol) {
      ADD_FAILURE() << name << "[" << i << "]: got " << got[i] << " want " << want[i] << " tol " << tol;
      ++bad;
    }
  }
}

TEST(LpipsReference, LayerBackwardMatchesFiniteDifferences) {
  const int c = 3, h = 2, w = 3;
  auto f0 = random_image(c * h * w, 5), f1 = random_image(c * h * w, 6);
  for (int k = 0; k < c; ++k) f1[k * h * w + 1] = 0.0;  // a target pixel with zero features
  const std::vector<float> lin = {0.3f, 1.2f, 0.7f};
  const auto g = rn::lpips_layer_backward(f0, f1, lin, c, h, w, 1.7);
  const auto n = test::numeric_gradient(
      [&](const std::vector<double>& x) { return 1.7 * rn::lpips_layer_forward(x, f1, lin, c, h, w); }, f0, 1e-6);
  expect_grad_close(g, n, 1e-8, 1e-6, "v_f0");
  // At f0 = 0 the gradient is finite (the eps keeps the norm away from zero).
  for (int k = 0; k < c; ++k) f0[k * h * w] = 0.0;
  for (double v : rn::lpips_layer_backward(f0, f1, lin, c, h, w, 1.0)) EXPECT_TRUE(std::isfinite(v));
}

TEST(LpipsReference, MaxpoolBackwardMatchesFiniteDifferences) {
  const int c = 2, h = 5, w = 3;  // odd: the last row and column are dropped
  const auto x = random_image(c * h * w, 8), g = random_image(c * (h / 2) * (w / 2), 9);
  auto loss = [&](const std::vector<double>& v) {
    const auto y = rn::maxpool2x2_forward(v, c, h, w);
    double s = 0.0;
    for (size_t i = 0; i < y.size(); ++i) s += y[i] * g[i];
    return s;
  };
  expect_grad_close(rn::maxpool2x2_backward(x, g, c, h, w), test::numeric_gradient(loss, x, 1e-7), 1e-7, 1e-6, "v_in");
}

TEST(LpipsReference, WholeBackwardMatchesFiniteDifferences) {
  const rn::LpipsWeights wt = rn::random_lpips_weights(tiny_config(), 11);
  for (auto [h, w] : {std::pair{8, 8}, std::pair{7, 5}}) {
    SCOPED_TRACE(::testing::Message() << w << "x" << h);
    const auto pred = random_image(3 * h * w, 12), target = random_image(3 * h * w, 13);
    const auto g = rn::lpips_backward(wt, pred, target, h, w, 2.0);
    const auto n = test::numeric_gradient(
        [&](const std::vector<double>& x) { return 2.0 * rn::lpips_forward(wt, x, target, h, w); }, pred, 1e-6);
    expect_grad_close(g, n, 1e-7, 1e-4, "v_pred");
  }
}

TEST(LpipsReference, IdenticalImagesGiveZero) {
  const rn::LpipsWeights wt = rn::random_lpips_weights(tiny_config(), 1);
  const auto img = random_image(3 * 6 * 6, 2);
  EXPECT_EQ(rn::lpips_forward(wt, img, img, 6, 6), 0.0);
  for (double v : rn::lpips_backward(wt, img, img, 6, 6)) EXPECT_EQ(v, 0.0);
}

TEST(LpipsReference, ValidateRejectsBadWeights) {
  rn::LpipsWeights wt = rn::random_lpips_weights(tiny_config(), 1);
  wt.lins[1][0] = -0.1f;
  EXPECT_THROW(wt.validate(), std::invalid_argument);
  wt = rn::random_lpips_weights(tiny_config(), 1);
  wt.convs[2].weight.pop_back();
  EXPECT_THROW(wt.validate(), std::invalid_argument);
  rn::VggConfig c;
  EXPECT_THROW(c.validate(), std::invalid_argument);  // no blocks
  c.blocks = {{4, 0}};
  EXPECT_THROW(c.validate(), std::invalid_argument);
}

// Shared with `handsplat selftest`; the reasons are in handsplat/ref/tolerances.hpp.
constexpr double kLossRtol = ref::tol::kLpipsValue.rtol, kGradAtolRel = ref::tol::kLpipsGrad.atol_rel;

class LpipsDevice : public test::ClTest {
 protected:
  ocl::DeviceBuffer<float> up(const std::vector<double>& v) {
    const std::vector<float> f(v.begin(), v.end());
    return ocl::DeviceBuffer<float>(ctx_, queue_, std::span<const float>(f));
  }

  void check(ops::Lpips& lp, const rn::LpipsWeights& wt, int h, int w, uint32_t seed) {
    SCOPED_TRACE(::testing::Message() << w << "x" << h);
    const auto pred = random_image(3 * h * w, seed), target = random_image(3 * h * w, seed + 1);
    auto dp = up(pred), dt = up(target);
    const double got = lp.forward(queue_, dp, dt, h, w);
    const double want = rn::lpips_forward(wt, pred, target, h, w);
    EXPECT_NEAR(got, want, kLossRtol * std::abs(want) + ref::tol::kLpipsValue.atol);
    double sum = 0.0;
    for (double v : lp.layer_losses()) sum += v;
    EXPECT_NEAR(sum, got, 1e-9 * std::abs(got) + 1e-12);

    ocl::DeviceBuffer<float> v;
    lp.backward(queue_, 0.5f, v);
    const auto gv = v.read(queue_);
    const auto gw = rn::lpips_backward(wt, pred, target, h, w, 0.5);
    double gmax = 0.0;
    for (double x : gw) gmax = std::max(gmax, std::abs(x));
    std::vector<double> g(gv.begin(), gv.end());
    expect_grad_close(g, gw, kGradAtolRel * gmax + 1e-12, ref::tol::kLpipsGrad.rtol, "v_pred");
  }
};

TEST_F(LpipsDevice, ReducedVggMatchesReference) {
  const rn::LpipsWeights wt = rn::random_lpips_weights(reduced_vgg(), 21);
  ops::Lpips lp(ctx_, queue_, wt);
  check(lp, wt, 32, 32, 1);  // every block down to 2x2
  check(lp, wt, 13, 11, 2);  // pools floor 13x11 -> 6x5 -> 3x2 -> 1x1 -> 0x0: the last block is empty
  check(lp, wt, 1, 1, 3);    // one pixel: only block 1
  check(lp, wt, 2, 35, 4);   // a strip wider than two vector chunks
}

TEST_F(LpipsDevice, FullVgg16WidthsMatchReference) {
  const rn::LpipsWeights wt = rn::random_lpips_weights(rn::VggConfig::vgg16(), 7);
  ops::Lpips lp(ctx_, queue_, wt);
  check(lp, wt, 16, 16, 5);
}

TEST_F(LpipsDevice, TargetReuseAccumulateAndErrors) {
  const rn::LpipsWeights wt = rn::random_lpips_weights(tiny_config(), 31);
  ops::Lpips lp(ctx_, queue_, wt);
  const int h = 9, w = 6;
  const auto a = random_image(3 * h * w, 1), b = random_image(3 * h * w, 2), t = random_image(3 * h * w, 3);
  auto da = up(a), db = up(b), dt = up(t);
  ocl::DeviceBuffer<float> v;
  EXPECT_THROW(lp.forward(queue_, da), std::logic_error);  // no target yet
  lp.set_target(queue_, dt, h, w);
  EXPECT_THROW(lp.backward(queue_, 1.f, v), std::logic_error);  // no forward yet
  EXPECT_NEAR(lp.forward(queue_, da), rn::lpips_forward(wt, a, t, h, w), 1e-5);
  EXPECT_NEAR(lp.forward(queue_, db), rn::lpips_forward(wt, b, t, h, w), 1e-5);  // same target, new prediction
  EXPECT_NEAR(lp.forward(queue_, dt), 0.0, 1e-9);

  lp.forward(queue_, da);
  lp.backward(queue_, 1.f, v);
  const auto once = v.read(queue_);
  lp.backward(queue_, 1.f, v, true);
  const auto twice = v.read(queue_);
  for (size_t i = 0; i < once.size(); ++i) ASSERT_NEAR(twice[i], 2 * once[i], 1e-6 * std::abs(once[i]) + 1e-12) << i;

  auto small = up(random_image(3 * h * w - 1, 4));
  try {
    lp.forward(queue_, small);
    FAIL() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("expected 3*h*w = 162"), std::string::npos) << e.what();
  }
  EXPECT_THROW(lp.set_target(queue_, small, h, w), std::invalid_argument);
  EXPECT_THROW(lp.set_target(queue_, dt, 0, w), std::invalid_argument);
}

}  // namespace
}  // namespace handsplat
