// The device masked SSIM loss (kernels/loss/ssim.cl) against the double reference
// (host/ref/loss/losses.cpp, itself checked against finite differences in tests/ref/): value and
// gradient on odd sizes around the 16-lane row blocks, random, empty and full masks, gradient
// accumulation and weighting, and size validation.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "handsplat/ops/loss/ssim.hpp"
#include "handsplat/ref/loss/losses.hpp"
#include "handsplat/ref/random_inputs.hpp"
#include "handsplat/ref/tolerances.hpp"
#include "support/cl_fixture.hpp"

namespace handsplat::test {
namespace {

// Shared with `handsplat selftest`; the reasons are in handsplat/ref/tolerances.hpp.
constexpr double kValueAtol = ref::tol::kSsimValueAtol;
constexpr double kGradRtol = ref::tol::kSsimGrad.rtol;
constexpr double kGradAtolRel = ref::tol::kSsimGrad.atol_rel;

using ref::uniform;

std::vector<double> to_d(const std::vector<float>& v) { return {v.begin(), v.end()}; }

class LossSsim : public ClTest {
 protected:
  void compare(int C, int H, int W, const std::vector<float>& mask, float weight, unsigned seed) {
    const size_t P = static_cast<size_t>(H) * W;
    const auto x = uniform(C * P, seed), y = uniform(C * P, seed + 1);
    auto g0 = uniform(C * P, seed + 2);  // existing gradient: the op must add to it
    ocl::DeviceBuffer<float> dx(ctx_, queue_, x), dy(ctx_, queue_, y), dm(ctx_, queue_, mask), dg(ctx_, queue_, g0);
    ops::SsimLoss loss(ctx_);
    const double got = loss.forward_backward(queue_, dx, dy, dm, C, H, W, weight, dg);
    const auto grad = dg.read(queue_);
    const auto want = ref::ssim_loss(to_d(x), to_d(y), to_d(mask), C, H, W);
    EXPECT_NEAR(got, want.value, kValueAtol) << C << "x" << H << "x" << W;
    double gmax = 0;
    for (double g : want.grad) gmax = std::max(gmax, std::abs(weight * g));
    for (size_t i = 0; i < grad.size(); ++i) {
      const double w = g0[i] + weight * want.grad[i];
      ASSERT_TRUE(std::isfinite(grad[i])) << "grad[" << i << "]";
      ASSERT_NEAR(grad[i] - g0[i], w - g0[i], kGradAtolRel * gmax + kGradRtol * std::abs(w - g0[i]))
          << "grad[" << i << "] of " << C << "x" << H << "x" << W << " got " << grad[i] << " want " << w;
    }
  }
};

using ref::random_mask;

TEST_F(LossSsim, OddSizesRandomMask) {
  compare(3, 9, 13, random_mask(9 * 13, 1, 0.5), 0.2f, 10);
  compare(3, 29, 37, random_mask(29 * 37, 2, 0.5), 1.0f, 20);
  compare(1, 1, 1, {1.f}, 1.0f, 30);
}

TEST_F(LossSsim, FullMaskAndWideRows) {
  compare(3, 29, 37, std::vector<float>(29 * 37, 1.f), 0.2f, 40);
  compare(2, 20, 64, std::vector<float>(20 * 64, 1.f), 0.2f, 50);  // every block on the fast path but the borders
}

TEST_F(LossSsim, EmptyMaskIsZeroAndLeavesGradient) {
  const int C = 3, H = 9, W = 13;
  const size_t P = H * W;
  const auto x = uniform(C * P, 3), g0 = uniform(C * P, 4);
  ocl::DeviceBuffer<float> dx(ctx_, queue_, x), dm(ctx_, P), dg(ctx_, queue_, g0);
  dm.fill(queue_, 0.f);
  ops::SsimLoss loss(ctx_);
  EXPECT_EQ(loss.forward_backward(queue_, dx, dx, dm, C, H, W, 0.2f, dg), 0.0);
  EXPECT_EQ(dg.read(queue_), g0);
}

TEST_F(LossSsim, IdenticalImagesGiveZeroLoss) {
  const int C = 3, H = 17, W = 21;
  const auto x = uniform(C * H * W, 5);
  ocl::DeviceBuffer<float> dx(ctx_, queue_, x), dm(ctx_, H * W), dg(ctx_, C * H * W);
  dm.fill(queue_, 1.f);
  dg.fill(queue_, 0.f);
  ops::SsimLoss loss(ctx_);
  EXPECT_NEAR(loss.forward_backward(queue_, dx, dx, dm, C, H, W, 1.f, dg), 0.0, 1e-5);
  for (float g : dg.read(queue_)) ASSERT_NEAR(g, 0.f, 1e-5);
}

TEST_F(LossSsim, RejectsMismatchedSizes) {
  ocl::DeviceBuffer<float> a(ctx_, 3 * 9 * 13), m(ctx_, 9 * 12), g(ctx_, 3 * 9 * 13);
  ops::SsimLoss loss(ctx_);
  try {
    loss.forward_backward(queue_, a, a, m, 3, 9, 13, 1.f, g);
    FAIL() << "expected a size error";
  } catch (const std::invalid_argument& e) {
    EXPECT_STREQ(e.what(), "SsimLoss: mask has 108 floats, expected H*W = 117");
  }
}

}  // namespace
}  // namespace handsplat::test
