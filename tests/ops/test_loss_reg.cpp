// L_color and L_scale on the device (kernels/loss/gaussian_reg.cl) against the double reference,
// for counts around the 256-Gaussian chunk, one Gaussian, RGB and 5 feature channels; and the
// run-to-run bit identity of the (atomic-free) sums.
#include <gtest/gtest.h>

#include <random>

#include "handsplat/ops/loss/gaussian_reg.hpp"
#include "handsplat/ref/loss/losses.hpp"
#include "support/cl_fixture.hpp"
#include "support/random_data.hpp"

namespace handsplat::test {
namespace {

std::vector<float> uniform(size_t n, unsigned seed, float lo = 0.f, float hi = 1.f) {
  return uniform_vector<float>(seed, n, lo, hi);
}

class LossReg : public ClTest {};

TEST_F(LossReg, ColorMatchesReference) {
  ops::GaussianReg reg(ctx_);
  for (int C : {3, 5})
    for (size_t n : {size_t{1}, size_t{255}, size_t{257}, size_t{1500}}) {
      const auto c = uniform(n * C, 1 + C), g0 = uniform(n * C, 2);
      ocl::DeviceBuffer<float> dc(ctx_, queue_, c), dg(ctx_, queue_, g0);
      const double got = reg.color_loss(queue_, dc, n, C, 0.1f, dg);
      const auto want = ref::color_loss({c.begin(), c.end()}, C);
      EXPECT_NEAR(got, want.value, 1e-6 + 1e-5 * want.value) << "n = " << n << " C = " << C;
      const auto grad = dg.read(queue_);
      // Entries whose colour sits within float rounding of the mean may take the other sign.
      for (size_t i = 0; i < grad.size(); ++i)
        ASSERT_NEAR(grad[i], g0[i] + 0.1 * want.grad[i], 1e-6 + 1e-4 * std::abs(0.1 * want.grad[i]))
            << "grad[" << i << "] n = " << n << " C = " << C;
    }
}

TEST_F(LossReg, ScaleMatchesReference) {
  ops::GaussianReg reg(ctx_);
  for (size_t n : {size_t{1}, size_t{5}, size_t{257}, size_t{3000}}) {
    const auto s = uniform(n * 3, 3, 0.001f, 0.05f), g0 = uniform(n * 3, 4);
    ocl::DeviceBuffer<float> ds(ctx_, queue_, s), dg(ctx_, queue_, g0);
    const double got = reg.scale_loss(queue_, ds, n, 100.f, dg);
    const auto want = ref::scale_loss({s.begin(), s.end()});
    EXPECT_NEAR(got, want.value, 1e-5 * want.value) << "n = " << n;
    const auto grad = dg.read(queue_);
    for (size_t i = 0; i < grad.size(); ++i)
      ASSERT_NEAR(grad[i], g0[i] + 100.0 * want.grad[i], 1e-6 * (1 + std::abs(g0[i]))) << "grad[" << i << "]";
  }
}

TEST_F(LossReg, SumsAreBitIdenticalAcrossRuns) {
  ops::GaussianReg reg(ctx_);
  const size_t n = 5000;
  const auto c = uniform(n * 3, 5);
  ocl::DeviceBuffer<float> dc(ctx_, queue_, c), dg(ctx_, n * 3);
  dg.fill(queue_, 0.f);
  const double a = reg.color_loss(queue_, dc, n, 3, 1.f, dg), b = reg.color_loss(queue_, dc, n, 3, 1.f, dg);
  EXPECT_EQ(a, b);
  EXPECT_EQ(reg.scale_loss(queue_, dc, n, 1.f, dg), reg.scale_loss(queue_, dc, n, 1.f, dg));
}

TEST_F(LossReg, EmptyAndMismatched) {
  ops::GaussianReg reg(ctx_);
  ocl::DeviceBuffer<float> e(ctx_, 0), b(ctx_, 8);
  EXPECT_EQ(reg.color_loss(queue_, e, 0, 3, 1.f, e), 0.0);
  EXPECT_EQ(reg.scale_loss(queue_, e, 0, 1.f, e), 0.0);
  try {
    reg.scale_loss(queue_, b, 3, 1.f, b);
    FAIL();
  } catch (const std::invalid_argument& e2) {
    EXPECT_STREQ(e2.what(), "GaussianReg::scale_loss: scales has 8 and grad 8 floats, expected n*3 = 9");
  }
}

}  // namespace
}  // namespace handsplat::test
