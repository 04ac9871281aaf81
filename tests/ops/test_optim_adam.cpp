// The device Adam (kernels/optim/adam.cl) against the double reference over several steps with two
// parameter groups of ragged sizes and a gap that no group owns; the log-linear schedule's end
// points; NaN/Inf rejection naming the group or loss term and the iteration, parameters untouched.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "handsplat/ops/optim/adam.hpp"
#include "handsplat/ref/optim/adam.hpp"
#include "handsplat/ref/tolerances.hpp"
#include "support/cl_fixture.hpp"
#include "support/random_data.hpp"

namespace handsplat::test {
namespace {

std::vector<float> uniform(size_t n, unsigned seed, float lo = -1.f, float hi = 1.f) {
  return uniform_vector<float>(seed, n, lo, hi);
}

class OptimAdam : public ClTest {};

TEST_F(OptimAdam, MatchesReferenceOverSteps) {
  const size_t total = 200;
  std::vector<ops::ParamGroup> groups{{"means", 0, 37, 1.6e-4f}, {"mlp", 50, 133, 1e-2f}};
  ops::Adam adam(ctx_, groups, total);
  auto p = uniform(total, 1);
  ocl::DeviceBuffer<float> dp(ctx_, queue_, p), dg(ctx_, total);
  std::vector<double> pm(p.begin(), p.begin() + 37), pl(p.begin() + 50, p.begin() + 183);
  ref::AdamStateD sm, sl;
  for (int it = 0; it < 6; ++it) {
    const auto g = uniform(total, 10 + it);
    dg.write(queue_, g);
    adam.step(queue_, dp, dg, it);
    ref::adam_step(pm, {g.begin(), g.begin() + 37}, sm, 1.6e-4, 0.9f, 0.999f, 1e-15);
    ref::adam_step(pl, {g.begin() + 50, g.begin() + 183}, sl, 1e-2, 0.9f, 0.999f, 1e-15);
  }
  EXPECT_EQ(adam.steps(), 6);
  const auto got = dp.read(queue_);
  for (size_t i = 0; i < 37; ++i) ASSERT_NEAR(got[i], pm[i], ref::tol::kAdamAtolSmallLr) << "means[" << i << "]";
  for (size_t i = 0; i < 133; ++i) ASSERT_NEAR(got[50 + i], pl[i], ref::tol::kAdamAtolLargeLr) << "mlp[" << i << "]";
  for (size_t i : {37, 49, 183, 199}) EXPECT_EQ(got[i], p[i]) << "ungrouped parameter " << i << " moved";
}

TEST(LogLinearSchedule, EndPointsAndMidpoint) {
  const ops::LogLinearSchedule s(1.6e-4, 1.6e-6, 1000);
  EXPECT_DOUBLE_EQ(s(0), 1.6e-4);
  EXPECT_DOUBLE_EQ(s(1000), 1.6e-6);
  EXPECT_DOUBLE_EQ(s(5000), 1.6e-6);  // clamped past the end
  EXPECT_DOUBLE_EQ(s(-3), 1.6e-4);
  EXPECT_NEAR(s(500), 1.6e-5, 1e-18);  // geometric mean halfway
  EXPECT_LT(s(501), s(500));
  EXPECT_THROW(ops::LogLinearSchedule(0.0, 1e-6, 10), std::invalid_argument);
}

TEST_F(OptimAdam, NonFiniteGradientStopsTheStep) {
  const size_t total = 100;
  ops::Adam adam(ctx_, {{"means", 0, 40, 1e-3f}, {"triplane", 40, 60, 1e-3f}}, total);
  const auto p = uniform(total, 2);
  auto g = uniform(total, 3);
  ocl::DeviceBuffer<float> dp(ctx_, queue_, p), dg(ctx_, queue_, g);
  adam.step(queue_, dp, dg, 0);
  const auto before = dp.read(queue_);
  const auto m_before = adam.first_moment().read(queue_);
  for (float bad : {std::nanf(""), INFINITY, -INFINITY}) {
    g[77] = bad;  // inside "triplane", on a full 16-lane block
    dg.write(queue_, g);
    try {
      adam.step(queue_, dp, dg, 41);
      FAIL() << "expected a non-finite gradient error";
    } catch (const std::runtime_error& e) {
      EXPECT_STREQ(e.what(),
                   "Adam: parameter group 'triplane' has a non-finite gradient (NaN or Inf) at iteration 41; step "
                   "skipped, parameters unchanged");
    }
    EXPECT_EQ(dp.read(queue_), before);
    EXPECT_EQ(adam.first_moment().read(queue_), m_before);
    EXPECT_EQ(adam.steps(), 1);
  }
  g[77] = 0.f;
  g[99] = NAN;  // the scalar tail of the last group
  dg.write(queue_, g);
  EXPECT_THROW(adam.step(queue_, dp, dg, 42), std::runtime_error);
}

TEST_F(OptimAdam, NonFiniteLossStopsTheStep) {
  ops::Adam adam(ctx_, {{"means", 0, 16, 1e-3f}}, 16);
  ocl::DeviceBuffer<float> dp(ctx_, 16), dg(ctx_, 16);
  dp.fill(queue_, 1.f);
  dg.fill(queue_, 0.5f);
  ops::LossReport report;
  report.add("ssim/left", 0.1, 0.2);
  report.add("mask/object", NAN, 1.0);
  try {
    adam.step(queue_, dp, dg, 7, &report);
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_STREQ(e.what(), "loss term 'mask/object' is nan at iteration 7");
  }
  for (float v : dp.read(queue_)) EXPECT_EQ(v, 1.f);
}

TEST_F(OptimAdam, RejectsBadGroups) {
  try {
    ops::Adam(ctx_, {{"a", 0, 10, 1e-3f}, {"b", 5, 10, 1e-3f}}, 20);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_STREQ(e.what(), "Adam: groups 'a' and 'b' overlap");
  }
  EXPECT_THROW(ops::Adam(ctx_, {{"a", 10, 11, 1e-3f}}, 20), std::invalid_argument);
  ops::Adam adam(ctx_, {{"a", 0, 10, 1e-3f}}, 10);
  adam.set_lr("a", 5e-4f);
  EXPECT_EQ(adam.lr("a"), 5e-4f);
  EXPECT_THROW(adam.set_lr("nope", 1e-3f), std::invalid_argument);
}

TEST(LossReportTest, TotalsAndFormat) {
  ops::LossReport r;
  r.iteration = 3;
  r.add("ssim", 0.5, 0.2);
  r.add("lbs", 0.001, 1000);
  EXPECT_DOUBLE_EQ(r.total(), 0.1 + 1.0);
  ASSERT_NE(r.find("lbs"), nullptr);
  EXPECT_EQ(r.find("vgg"), nullptr);
  EXPECT_EQ(r.format(), "iter 3: total 1.1 | ssim 0.5 (x0.2) | lbs 0.001 (x1000)");
  EXPECT_NO_THROW(r.check_finite());
  r.add("scale", 1e308, 100);
  try {
    r.check_finite();
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_STREQ(e.what(), "loss term 'scale' weighted by 100 is inf at iteration 3");
  }
}

}  // namespace
}  // namespace handsplat::test
