// The released code's temporal terms (train/temporal_terms.hpp): hand values, the neighbour rule,
// and the gradient of every term against central finite differences of the whole track (the L1
// kinks kept away from by construction), zero terms for equal neighbours, bad sizes refused.
#include <gtest/gtest.h>

#include <random>

#include "handsplat/train/temporal_terms.hpp"
#include "support/finite_diff.hpp"
#include "support/source_dir.hpp"

namespace handsplat::test {
namespace {

using train::Joints21;

const models::HandModel& right_hand() {
  static const models::HandModel m = models::HandModel::load(source_dir() / "data" / "models" / "procedural_right");
  return m;
}

constexpr int kP = models::kNumParams;

std::vector<double> random_track(int frames, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> n(0.0, 0.2);
  std::vector<double> v(static_cast<size_t>(frames) * kP);
  for (int t = 0; t < frames; ++t)
    for (int i = 0; i < kP; ++i)
      v[t * kP + i] = i >= models::kGammaOffset ? 0.3 * n(rng) + (i == kP - 1 ? 0.5 : 0) : n(rng);
  return v;
}

Joints21 joints_of(const std::vector<double>& track, int t, models::HandJacobians* jac = nullptr) {
  const auto p = models::HandParams::from_vector(Eigen::Map<const Eigen::Matrix<double, kP, 1>>(track.data() + t * kP));
  return jac ? right_hand().forward_with_jacobians(p, *jac).joints21 : right_hand().forward(p).joints21;
}

double total(const std::vector<double>& track, int frames, int t, const std::vector<Joints21>& init,
             const train::TemporalWeights& w) {
  models::HandJacobians jac;
  const auto j = joints_of(track, t, &jac);
  std::vector<double> g(track.size(), 0.0);
  const auto v = train::temporal_terms(track, frames, t, j, jac, init, w, g);
  return v.joints + v.global_orient + v.pose;
}

TEST(TemporalTerms, NeighbourIsThePreviousFrameExceptForTheFirst) {
  EXPECT_EQ(train::temporal_neighbour(0, 5), 1);
  EXPECT_EQ(train::temporal_neighbour(3, 5), 2);
  EXPECT_EQ(train::temporal_neighbour(4, 5), 3);
  EXPECT_THROW(train::temporal_neighbour(0, 1), std::invalid_argument);
  EXPECT_THROW(train::temporal_neighbour(5, 5), std::invalid_argument);
}

TEST(TemporalTerms, HandValuesOfTheRotationAndPoseTerms) {
  const int T = 2;
  std::vector<double> track(T * kP, 0.0), grad(T * kP, 0.0);
  track[kP + 0] = 0.3;                          // frame 1 Φ_x
  track[kP + models::kThetaOffset + 4] = -0.6;  // frame 1 θ of joint 2, y
  models::HandJacobians jac;
  const auto j = joints_of(track, 1, &jac);
  const auto v = train::temporal_terms(track, T, 1, j, jac, {}, {0.0, 2.0, 3.0}, grad);
  EXPECT_DOUBLE_EQ(v.global_orient, 2.0 * 0.3);
  EXPECT_DOUBLE_EQ(v.pose, 3.0 * 0.6 / 3.0);
  EXPECT_DOUBLE_EQ(grad[kP + 0], 2.0);
  EXPECT_DOUBLE_EQ(grad[0], -2.0);  // the neighbour's row moves the other way
  EXPECT_DOUBLE_EQ(grad[kP + models::kThetaOffset + 4], -1.0);
  EXPECT_DOUBLE_EQ(grad[models::kThetaOffset + 4], 1.0);
}

TEST(TemporalTerms, GradientMatchesFiniteDifferences) {
  const int T = 4;
  const auto track = random_track(T, 3);
  std::vector<Joints21> init;
  const auto other = random_track(T, 4);
  for (int t = 0; t < T; ++t) init.push_back(joints_of(other, t));
  const train::TemporalWeights w{5.0, 0.7, 0.4};
  for (int t : {0, 2, 3}) {
    models::HandJacobians jac;
    const auto j = joints_of(track, t, &jac);
    std::vector<double> grad(track.size(), 0.0);
    train::temporal_terms(track, T, t, j, jac, init, w, grad);
    constexpr double kStep = 1e-6;
    // Random data keeps every difference far from 0 relative to the step, so the L1 terms are smooth here.
    auto x = track;
    for (size_t i = 0; i < track.size(); ++i) {
      const double fd = central_difference([&] { return total(x, T, t, init, w); }, x[i], kStep);
      ASSERT_NEAR(grad[i], fd, 1e-6 + 1e-5 * std::abs(fd)) << "frame " << t << " parameter " << i;
    }
  }
}

TEST(TemporalTerms, EqualNeighboursCostNothing) {
  const int T = 3;
  auto track = random_track(1, 5);
  track.insert(track.end(), track.begin(), track.end());
  track.insert(track.end(), track.begin(), track.begin() + kP);
  std::vector<Joints21> init(T, joints_of(track, 0));
  models::HandJacobians jac;
  const auto j = joints_of(track, 1, &jac);
  std::vector<double> grad(track.size(), 0.0);
  const auto v = train::temporal_terms(track, T, 1, j, jac, init, {1.0, 1.0, 1.0}, grad);
  EXPECT_NEAR(v.joints, 0.0, 1e-12);
  EXPECT_EQ(v.global_orient, 0.0);
  EXPECT_EQ(v.pose, 0.0);
}

TEST(TemporalTerms, RefusesMismatchedSizes) {
  std::vector<double> track(2 * kP, 0.0), grad(kP, 0.0);
  models::HandJacobians jac;
  const auto j = joints_of(track, 0, &jac);
  EXPECT_THROW(train::temporal_terms(track, 2, 0, j, jac, {}, {0, 1, 0}, grad), std::invalid_argument);
  grad.resize(2 * kP);
  EXPECT_THROW(train::temporal_terms(track, 2, 0, j, jac, {}, {1, 0, 0}, grad),
               std::invalid_argument);  // no initial joints
}

}  // namespace
}  // namespace handsplat::test
