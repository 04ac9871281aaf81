// Tests of eval/alignment.hpp: Umeyama on exact pairs, the 24 cube rotations, bounding-box centring,
// and multi-start scaled ICP recovering a known similarity of an asymmetric, egg-like point cloud.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <random>
#include <stdexcept>
#include <string>

#include "handsplat/eval/alignment.hpp"
#include "support/error_of.hpp"

namespace handsplat::eval {
namespace {

using handsplat::test::error_of;

// An egg with a bump (cm): no rotation maps it onto itself, so ICP's answer is unique.
PointSet egg(int n, uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g(0, 1);
  const Eigen::Vector3d bump_dir = Eigen::Vector3d(0.3, 0.8, 0.5).normalized();
  PointSet p(n, 3);
  for (int i = 0; i < n; ++i) {
    Eigen::Vector3d u(g(rng), g(rng), g(rng));
    u.normalize();
    const double r = 1.0 + 0.35 * std::exp(-(u - bump_dir).squaredNorm() / 0.08);
    const Eigen::Vector3d x = r * u;
    p.row(i) << 4.0 * x.x() * (1.0 + 0.2 * x.x()), 2.5 * x.y(), 1.6 * x.z();
  }
  return p;
}

Eigen::Matrix3d random_rotation(uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g(0, 1);
  return Eigen::Quaterniond(g(rng), g(rng), g(rng), g(rng)).normalized().toRotationMatrix();
}

double angle_deg(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return Eigen::AngleAxisd(a.transpose() * b).angle() * 180.0 / M_PI;
}

TEST(Alignment, UmeyamaRecoversExactPairs) {
  const PointSet src = egg(50, 1);
  Similarity t;
  t.scale = 0.7;
  t.rotation = random_rotation(2);
  t.translation = Eigen::Vector3d(1, -2, 3);
  const Similarity got = umeyama_similarity(src, t.apply(src));
  EXPECT_NEAR(got.scale, 0.7, 1e-12);
  EXPECT_LT((got.rotation - t.rotation).norm(), 1e-12);
  EXPECT_LT((got.translation - t.translation).norm(), 1e-12);
  EXPECT_NEAR(got.rotation.determinant(), 1.0, 1e-12);
}

TEST(Alignment, UmeyamaRejectsBadInput) {
  const PointSet a = egg(5, 1);
  EXPECT_EQ(error_of([&] { umeyama_similarity(a, a.topRows(4)); }),
            "umeyama_similarity: 5 source and 4 destination points, expected equal counts");
  EXPECT_EQ(error_of([&] { umeyama_similarity(a.topRows(2), a.topRows(2)); }),
            "umeyama_similarity: 2 point pairs, expected at least 3");
}

TEST(Alignment, CubeRotationsAreTheOctahedralGroup) {
  const auto rs = cube_rotations();
  ASSERT_EQ(rs.size(), 24u);
  EXPECT_TRUE(rs[0].isIdentity());
  for (size_t i = 0; i < rs.size(); ++i) {
    EXPECT_TRUE((rs[i] * rs[i].transpose()).isIdentity(1e-15));
    EXPECT_NEAR(rs[i].determinant(), 1.0, 1e-15);
    for (size_t j = 0; j < i; ++j) EXPECT_GT((rs[i] - rs[j]).norm(), 1.0) << i << " vs " << j;
  }
}

TEST(Alignment, CentreBoundingBox) {
  PointSet p(3, 3);
  p << 1, 2, 3, 5, 2, -1, 3, 10, 0;
  const PointSet c = centre_bounding_box(p);
  EXPECT_TRUE((c.colwise().minCoeff() + c.colwise().maxCoeff()).isZero(1e-15));
  EXPECT_DOUBLE_EQ(c(0, 0), -2.0);  // x box [1, 5], centre 3
  EXPECT_DOUBLE_EQ(c(2, 1), 4.0);   // y box [2, 10], centre 6
  EXPECT_DOUBLE_EQ(c(0, 2), 2.0);   // z box [-1, 3], centre 1
  EXPECT_NE(error_of([&] { centre_bounding_box(PointSet(0, 3)); }).find("is empty"), std::string::npos);
}

// The truth is s·R·pred + t of the same points; ICP from the 24 starts must find (s, R, t).
TEST(Alignment, IcpRecoversKnownSimilarity) {
  const PointSet pred = egg(1500, 3);
  for (uint32_t seed : {11u, 12u, 13u}) {
    Similarity t;
    t.scale = 1.3;
    t.rotation = random_rotation(seed);
    t.translation = Eigen::Vector3d(3.0, -2.0, 5.0);
    const PointSet gt = t.apply(pred);
    const IcpResult r = align_similarity(pred, gt);
    SCOPED_TRACE("seed " + std::to_string(seed) + ", rotation " +
                 std::to_string(angle_deg(Eigen::Matrix3d::Identity(), t.rotation)) + " deg, start " +
                 std::to_string(r.start));
    EXPECT_NEAR(r.transform.scale, 1.3, 1e-6);
    EXPECT_LT(angle_deg(r.transform.rotation, t.rotation), 1e-4);
    EXPECT_LT((r.transform.translation - t.translation).norm(), 1e-5);
    EXPECT_LT(r.cd_squared, 1e-10);
    EXPECT_EQ(r.inliers, 1500u);
  }
}

// As the evaluation uses it: both sets bounding-box centred first, which leaves a residual offset
// (the box of a rotated set is not the rotated box) that ICP must absorb.
TEST(Alignment, IcpAfterCentringReachesZeroChamfer) {
  const PointSet pred = egg(1200, 4);
  Similarity t;
  t.scale = 1.3;
  t.rotation = random_rotation(21);
  t.translation = Eigen::Vector3d(-4.0, 1.0, 2.0);
  const PointSet p = centre_bounding_box(pred), g = centre_bounding_box(t.apply(pred));
  const IcpResult r = align_similarity(p, g);
  EXPECT_NEAR(r.transform.scale, 1.3, 1e-6);
  EXPECT_LT(angle_deg(r.transform.rotation, t.rotation), 1e-4);
  const ChamferDistances d = chamfer_distances(r.transform.apply(p), g);
  EXPECT_LT(chamfer_squared(d), 1e-10);
  EXPECT_NEAR(f_score(d, 1.0), 1.0, 1e-6);
}

// Different samples of the same surface with noise: no exact pairs, the shape still aligns closely.
TEST(Alignment, IcpAlignsIndependentNoisySamples) {
  PointSet pred = egg(2500, 5);
  const PointSet truth_shape = egg(3000, 6);
  std::mt19937 rng(7);
  std::normal_distribution<double> noise(0, 0.03);
  for (Eigen::Index i = 0; i < pred.rows(); ++i) pred.row(i) += Eigen::RowVector3d(noise(rng), noise(rng), noise(rng));
  Similarity t;
  t.scale = 0.8;
  t.rotation = random_rotation(31);
  t.translation = Eigen::Vector3d(0.5, 0.5, -1.0);
  // The truth is the transform's image, so aligning pred onto it should find t again.
  const IcpResult r = align_similarity(pred, t.apply(truth_shape));
  EXPECT_NEAR(r.transform.scale, 0.8, 0.01);
  EXPECT_LT(angle_deg(r.transform.rotation, t.rotation), 1.0);
  EXPECT_LT(r.cd_squared, 0.05);
}

TEST(Alignment, IcpRejectsBadInput) {
  const PointSet p = egg(10, 1);
  EXPECT_NE(error_of([&] { align_similarity(PointSet(0, 3), p); }).find("ICP prediction is empty"), std::string::npos);
  EXPECT_NE(error_of([&] { align_similarity(p, PointSet(0, 3)); }).find("ICP truth is empty"), std::string::npos);
  IcpOptions o;
  o.gate = 0;
  EXPECT_EQ(error_of([&] { align_similarity(p, p, o); }), "ICP gate is 0, expected > 0");
  o = IcpOptions{};
  o.keep_starts = 0;
  EXPECT_EQ(error_of([&] { align_similarity(p, p, o); }), "ICP keep_starts is 0, expected >= 1");
}

}  // namespace
}  // namespace handsplat::eval
