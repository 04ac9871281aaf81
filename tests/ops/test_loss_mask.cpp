// The device mask loss (kernels/loss/mask_loss.cl) against the double reference: L1 and L2, odd
// sizes, empty and full masks, gradient accumulation; and mask_union against a host maximum.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <tuple>

#include "handsplat/ops/loss/mask_loss.hpp"
#include "handsplat/ref/loss/losses.hpp"
#include "handsplat/ref/random_inputs.hpp"
#include "handsplat/ref/tolerances.hpp"
#include "support/cl_fixture.hpp"

namespace handsplat::test {
namespace {

// Shared with `handsplat selftest` (handsplat/ref/tolerances.hpp).
constexpr double kValueRtol = ref::tol::kMaskValue.rtol;
constexpr double kValueAtol = ref::tol::kMaskValue.atol;
constexpr double kGradAtol = ref::tol::kMaskGradAtol;

using ref::random_mask;
using ref::uniform;
std::vector<double> to_d(const std::vector<float>& v) { return {v.begin(), v.end()}; }

class LossMask : public ClTest {
 protected:
  void compare(int C, int H, int W, const std::vector<float>& m, const std::vector<float>& u, ops::MaskNorm norm,
               unsigned seed) {
    const size_t P = static_cast<size_t>(H) * W;
    const auto x = uniform(C * P, seed), y = uniform(C * P, seed + 1), g0 = uniform(C * P, seed + 2);
    ocl::DeviceBuffer<float> dx(ctx_, queue_, x), dy(ctx_, queue_, y), dm(ctx_, queue_, m), du(ctx_, queue_, u),
        dg(ctx_, queue_, g0);
    ops::MaskLossOptions opt;
    opt.norm = norm;
    ops::MaskLoss loss(ctx_, opt);
    const auto got = loss.forward_backward(queue_, dx, dy, dm, du, C, H, W, dg);
    const auto want =
        ref::mask_loss(to_d(x), to_d(y), to_d(m), to_d(u), C, H, W, norm == ops::MaskNorm::kL2, 1.3, 10.0);
    EXPECT_NEAR(got.in_mask, want.in_mask, kValueAtol + kValueRtol * want.in_mask);
    EXPECT_NEAR(got.background, want.background, kValueAtol + kValueRtol * want.background);
    EXPECT_NEAR(got.total, want.total, kValueAtol + kValueRtol * want.total);
    const auto grad = dg.read(queue_);
    for (size_t i = 0; i < grad.size(); ++i)
      ASSERT_NEAR(grad[i], g0[i] + want.grad[i], kGradAtol) << "grad[" << i << "] " << C << "x" << H << "x" << W;
  }
};

TEST_F(LossMask, L1AndL2OnOddSizes) {
  for (auto norm : {ops::MaskNorm::kL1, ops::MaskNorm::kL2}) {
    compare(3, 9, 13, random_mask(117, 1, 0.4), random_mask(117, 2, 0.7), norm, 10);
    compare(3, 29, 37, random_mask(29 * 37, 3, 0.4), random_mask(29 * 37, 4, 0.7), norm, 20);
  }
}

TEST_F(LossMask, EmptyAndFullMasks) {
  const size_t P = 29 * 37;
  compare(3, 29, 37, std::vector<float>(P, 0.f), std::vector<float>(P, 0.f), ops::MaskNorm::kL1, 30);  // all background
  compare(3, 29, 37, std::vector<float>(P, 1.f), std::vector<float>(P, 1.f), ops::MaskNorm::kL1, 40);  // no background
}

TEST_F(LossMask, OverAColourWithAreaNormalisers) {
  // The released code's form: background term against the colour behind the render, each term over
  // its own area; sizes that are not multiples of the 16-pixel lanes or the row group.
  for (auto [C, H, W] : {std::tuple{3, 9, 13}, {3, 29, 37}, {1, 1, 1}, {3, 16, 17}}) {
    const size_t P = static_cast<size_t>(H) * W;
    const auto m = random_mask(P, 60 + H, 0.4), u0 = random_mask(P, 61 + H, 0.5);
    std::vector<float> u(P);
    for (size_t p = 0; p < P; ++p) u[p] = std::max(m[p], u0[p]);
    const auto x = uniform(C * P, 62), y = uniform(C * P, 63), g0 = uniform(C * P, 64);
    ocl::DeviceBuffer<float> dx(ctx_, queue_, x), dy(ctx_, queue_, y), dm(ctx_, queue_, m), du(ctx_, queue_, u),
        dg(ctx_, queue_, g0);
    ops::MaskTermScales s;
    s.in_norm = 1.0 / 7, s.background_norm = 1.0 / 11;
    s.background[0] = 0.2f, s.background[1] = 0.5f, s.background[2] = 0.9f;
    ops::MaskLoss loss(ctx_);
    const auto got = loss.forward_backward(queue_, dx, dy, dm, du, C, H, W, s, dg);
    const auto want = ref::mask_loss(to_d(x), to_d(y), to_d(m), to_d(u), C, H, W, false, 1.3, 10.0, 1.0 / 7, 1.0 / 11,
                                     {0.2, 0.5, 0.9});
    EXPECT_NEAR(got.in_mask, want.in_mask, kValueAtol + kValueRtol * want.in_mask);
    EXPECT_NEAR(got.background, want.background, kValueAtol + kValueRtol * want.background);
    const auto grad = dg.read(queue_);
    // The float lanes agree with the double reference except where pred sits on b in float but not in
    // double (sign flips): uniform data makes an exact tie vanishingly rare.
    for (size_t i = 0; i < grad.size(); ++i)
      ASSERT_NEAR(grad[i], g0[i] + want.grad[i], kGradAtol) << "grad[" << i << "] " << C << "x" << H << "x" << W;

    ocl::DeviceBuffer<float> comp;
    loss.composite(queue_, dx, dm, s.background, C, H, W, comp);
    const auto want_c = ref::mask_composite(to_d(x), to_d(m), C, {0.2, 0.5, 0.9});
    const auto got_c = comp.read(queue_);
    ASSERT_EQ(got_c.size(), want_c.size());
    for (size_t i = 0; i < got_c.size(); ++i) ASSERT_NEAR(got_c[i], want_c[i], 1e-7) << "composite[" << i << "]";
    // vjp: v_x += m·v_out, against the composite's Jacobian (diagonal m) applied by hand.
    ocl::DeviceBuffer<float> vx(ctx_, queue_, g0), vout(ctx_, queue_, y);
    loss.composite_vjp(queue_, vout, dm, C, H, W, vx);
    const auto got_v = vx.read(queue_);
    for (size_t i = 0; i < got_v.size(); ++i)
      ASSERT_NEAR(got_v[i], g0[i] + m[i % P] * y[i], 1e-6) << "composite vjp[" << i << "]";
  }
}

TEST_F(LossMask, BlackBackgroundAndImageNormalisersAreTheDefault) {
  const int C = 3, H = 9, W = 13;
  const size_t P = H * W;
  const auto m = random_mask(P, 70, 0.4), u = random_mask(P, 71, 0.7);
  const auto x = uniform(C * P, 72), y = uniform(C * P, 73);
  ocl::DeviceBuffer<float> dx(ctx_, queue_, x), dy(ctx_, queue_, y), dm(ctx_, queue_, m), du(ctx_, queue_, u),
      g1(ctx_, queue_, std::vector<float>(C * P, 0.f)), g2(ctx_, queue_, std::vector<float>(C * P, 0.f));
  ops::MaskLoss loss(ctx_);
  const auto a = loss.forward_backward(queue_, dx, dy, dm, du, C, H, W, g1);
  ops::MaskTermScales s;  // the options' weights, 1/(C·H·W), black
  s.in_weight = loss.options().in_mask_weight;
  s.background_weight = loss.options().background_weight;
  const auto b = loss.forward_backward(queue_, dx, dy, dm, du, C, H, W, s, g2);
  EXPECT_EQ(a.total, b.total);
  EXPECT_EQ(g1.read(queue_), g2.read(queue_));
}

TEST_F(LossMask, UnionIsPixelwiseMax) {
  const int K = 3, H = 7, W = 19;
  const size_t P = H * W;
  std::vector<float> masks;
  for (int k = 0; k < K; ++k) {
    const auto m = random_mask(P, 50 + k, 0.3);
    masks.insert(masks.end(), m.begin(), m.end());
  }
  ocl::DeviceBuffer<float> dm(ctx_, queue_, masks), du;
  ops::MaskLoss loss(ctx_);
  loss.mask_union(queue_, dm, K, H, W, du);
  const auto u = du.read(queue_);
  ASSERT_EQ(u.size(), P);
  for (size_t p = 0; p < P; ++p)
    EXPECT_EQ(u[p], std::max({masks[p], masks[P + p], masks[2 * P + p]})) << "union[" << p << "]";
}

TEST_F(LossMask, RejectsMismatchedSizes) {
  ocl::DeviceBuffer<float> a(ctx_, 27), m(ctx_, 9), u(ctx_, 8), g(ctx_, 27);
  ops::MaskLoss loss(ctx_);
  EXPECT_THROW(
      {
        try {
          loss.forward_backward(queue_, a, a, m, u, 3, 3, 3, g);
        } catch (const std::invalid_argument& e) {
          EXPECT_STREQ(e.what(), "MaskLoss: union_mask has 8 floats, expected H*W = 9");
          throw;
        }
      },
      std::invalid_argument);
}

}  // namespace
}  // namespace handsplat::test
