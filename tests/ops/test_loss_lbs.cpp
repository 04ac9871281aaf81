// L_LBS on the device (kernels/loss/lbs_loss.cl) against the double reference, and the target
// builder (nanoflann) against a brute-force nearest-neighbour search on a synthetic template.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>

#include "handsplat/ops/loss/lbs_loss.hpp"
#include "handsplat/ref/loss/losses.hpp"
#include "handsplat/ref/random_inputs.hpp"
#include "support/cl_fixture.hpp"

namespace handsplat::test {
namespace {

using ref::uniform;

class LossLbs : public ClTest {};

TEST_F(LossLbs, MatchesReferenceAroundGroupSize) {
  ops::LbsLoss loss(ctx_);
  for (size_t n : {size_t{1}, size_t{63}, size_t{65}, size_t{1000}}) {
    const auto w = uniform(n * 16, 1), t = uniform(n * 16, 2), g0 = uniform(n * 16, 3);
    ocl::DeviceBuffer<float> dw(ctx_, queue_, w), dt(ctx_, queue_, t), dg(ctx_, queue_, g0);
    const double got = loss.forward_backward(queue_, dw, dt, n, 1000.f, dg);
    const auto want = ref::lbs_loss({w.begin(), w.end()}, {t.begin(), t.end()});
    EXPECT_NEAR(got, want.value, 1e-6 * want.value) << "n = " << n;
    const auto grad = dg.read(queue_);
    for (size_t i = 0; i < grad.size(); ++i)
      ASSERT_NEAR(grad[i], g0[i] + 1000.0 * want.grad[i], 1e-5 * (1 + std::abs(1000.0 * want.grad[i])))
          << "grad[" << i << "] n = " << n;
  }
}

TEST_F(LossLbs, RejectsWrongSizes) {
  ocl::DeviceBuffer<float> a(ctx_, 32), b(ctx_, 31);
  ops::LbsLoss loss(ctx_);
  try {
    loss.forward_backward(queue_, a, b, 2, 1.f, a);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_STREQ(e.what(), "LbsLoss: targets has 31 floats, expected n*16 = 32");
  }
}

models::HandModelData synthetic_hand(int V, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-0.1, 0.1);
  std::uniform_int_distribution<int> joint(0, 15);
  models::HandModelData h;
  h.name = "synthetic";
  h.v_template.resize(V, 3);
  h.weights = models::RowMatrixXd::Zero(V, 16);
  for (int v = 0; v < V; ++v) {
    for (int a = 0; a < 3; ++a) h.v_template(v, a) = u(rng);
    const int j = joint(rng);  // mostly one joint, a little of a neighbour
    h.weights(v, j) = 0.8;
    h.weights(v, (j + 1) % 16) = 0.2;
  }
  return h;
}

TEST(LbsTargets, MatchBruteForce) {
  const auto hand = synthetic_hand(500, 7);
  std::mt19937 rng(8);
  std::uniform_real_distribution<float> u(-0.1f, 0.1f);
  std::vector<float> pos(40 * 3);
  for (auto& p : pos) p = u(rng);
  ops::LbsTargetOptions opt;
  opt.k = 6;
  opt.similarity_l1 = 0.5;
  const auto got = ops::lbs_targets(hand, pos, opt);
  ASSERT_EQ(got.size(), 40u * 16);
  for (size_t i = 0; i < 40; ++i) {
    std::vector<int> order(500);
    std::iota(order.begin(), order.end(), 0);
    const Eigen::Vector3d p(pos[i * 3], pos[i * 3 + 1], pos[i * 3 + 2]);
    std::sort(order.begin(), order.end(), [&](int a, int b) {
      return (hand.v_template.row(a).transpose() - p).squaredNorm() <
             (hand.v_template.row(b).transpose() - p).squaredNorm();
    });
    Eigen::Matrix<double, 1, 16> acc = Eigen::Matrix<double, 1, 16>::Zero();
    int used = 0;
    for (int j = 0; j < 6; ++j)
      if ((hand.weights.row(order[j]) - hand.weights.row(order[0])).lpNorm<1>() <= 0.5) {
        acc += hand.weights.row(order[j]);
        ++used;
      }
    acc /= used;
    double row_sum = 0;
    for (int c = 0; c < 16; ++c) {
      EXPECT_NEAR(got[i * 16 + c], acc[c], 1e-6) << "target " << i << " joint " << c;
      row_sum += got[i * 16 + c];
    }
    EXPECT_NEAR(row_sum, 1.0, 1e-6);
  }
}

TEST(LbsTargets, ReleasedRuleMatchesBruteForce) {
  // The released code's rule: 6 nearest, kept where exp(-L1/0.02) > 0.9, weighted by exp(-d²). Half
  // of the vertices share their nearest neighbour's weights exactly, so both branches are exercised.
  auto hand = synthetic_hand(300, 17);
  for (int v = 1; v < 300; v += 2) hand.weights.row(v) = hand.weights.row(v - 1);
  std::mt19937 rng(18);
  std::uniform_real_distribution<float> u(-0.1f, 0.1f);
  std::vector<float> pos(30 * 3);
  for (auto& p : pos) p = u(rng);
  const auto opt = ops::released_lbs_target_options();
  EXPECT_EQ(opt.k, 6);
  EXPECT_NEAR(std::exp(-opt.similarity_l1 / 0.02), 0.9, 1e-12);
  const auto got = ops::lbs_targets(hand, pos, opt);
  for (size_t i = 0; i < 30; ++i) {
    std::vector<int> order(300);
    std::iota(order.begin(), order.end(), 0);
    const Eigen::Vector3d p(pos[i * 3], pos[i * 3 + 1], pos[i * 3 + 2]);
    auto d2 = [&](int a) { return (hand.v_template.row(a).transpose() - p).squaredNorm(); };
    std::sort(order.begin(), order.end(), [&](int a, int b) { return d2(a) < d2(b); });
    Eigen::Matrix<double, 1, 16> acc = Eigen::Matrix<double, 1, 16>::Zero();
    double used = 0;
    for (int j = 0; j < 6; ++j)
      if (std::exp(-(hand.weights.row(order[j]) - hand.weights.row(order[0])).lpNorm<1>() / 0.02) > 0.9) {
        acc += std::exp(-d2(order[j])) * hand.weights.row(order[j]);
        used += std::exp(-d2(order[j]));
      }
    acc /= used;
    for (int c = 0; c < 16; ++c) EXPECT_NEAR(got[i * 16 + c], acc[c], 1e-6) << "target " << i << " joint " << c;
  }
}

TEST(LbsTargets, OnAVertexWithKOneIsThatVertex) {
  const auto hand = synthetic_hand(50, 9);
  std::vector<float> pos{float(hand.v_template(17, 0)), float(hand.v_template(17, 1)), float(hand.v_template(17, 2))};
  ops::LbsTargetOptions opt;
  opt.k = 1;
  const auto t = ops::lbs_targets(hand, pos, opt);
  for (int c = 0; c < 16; ++c) EXPECT_NEAR(t[c], hand.weights(17, c), 1e-7);
}

TEST(LbsTargets, RejectsBadInput) {
  const auto hand = synthetic_hand(10, 10);
  EXPECT_THROW(ops::lbs_targets(hand, {0.f, 0.f}), std::invalid_argument);
  try {
    ops::lbs_targets(hand, {0.f, std::nanf(""), 0.f});
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_STREQ(e.what(), "lbs_targets: position 0 is not finite");
  }
}

}  // namespace
}  // namespace handsplat::test
