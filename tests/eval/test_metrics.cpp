// Tests of eval/metrics.hpp: a worked example by hand, KD-tree against brute force, analytic Chamfer
// values of self and translated copies, F-score thresholds, seeded sampling, and input errors.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <random>
#include <set>
#include <stdexcept>
#include <string>

#include "handsplat/eval/metrics.hpp"
#include "support/error_of.hpp"

namespace handsplat::eval {
namespace {

using handsplat::test::error_of;

PointSet make(std::initializer_list<std::array<double, 3>> rows) {
  PointSet p(static_cast<Eigen::Index>(rows.size()), 3);
  Eigen::Index i = 0;
  for (const auto& r : rows) p.row(i++) << r[0], r[1], r[2];
  return p;
}

PointSet random_points(int n, uint32_t seed, double extent) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-extent, extent);
  PointSet p(n, 3);
  for (int i = 0; i < n; ++i) p.row(i) << u(rng), u(rng), u(rng);
  return p;
}

// Root-relative, metres -> centimetres, as CD_h prepares its sets.
PointSet relative_cm(const PointSet& p, const Eigen::RowVector3d& root) {
  PointSet out = (p.rowwise() - root) * 100.0;
  return out;
}

// A worked example by hand (docs/evaluation.md), in metres with the root (0.10, 0, 0.50) for both sets.
TEST(Metrics, WorkedExampleByHand) {
  const Eigen::RowVector3d root(0.10, 0, 0.50);
  const PointSet pred = relative_cm(make({{0.12, 0, 0.50}, {0.14, 0, 0.50}, {0.12, 0.02, 0.50}}), root);
  const PointSet gt = relative_cm(make({{0.12, 0, 0.505}, {0.14, 0, 0.50}, {0.12, 0.02, 0.52}, {0.16, 0, 0.50}}), root);
  const ChamferDistances d = chamfer_distances(pred, gt);
  // By hand: d1 = (0.5, 0, 2, 2) cm for the truth points, d2 = (0.5, 0, 2) cm for the predicted ones.
  const std::vector<double> d1 = {0.5, 0, 2, 2}, d2 = {0.5, 0, 2};
  ASSERT_EQ(d.gt_to_pred.size(), d1.size());
  ASSERT_EQ(d.pred_to_gt.size(), d2.size());
  for (size_t j = 0; j < d1.size(); ++j) EXPECT_NEAR(d.gt_to_pred[j], d1[j], 1e-9) << "d1[" << j << "]";
  for (size_t i = 0; i < d2.size(); ++i) EXPECT_NEAR(d.pred_to_gt[i], d2[i], 1e-9) << "d2[" << i << "]";

  const double cd_sq = (0.25 + 0 + 4 + 4) / 4.0 + (0.25 + 0 + 4) / 3.0;
  EXPECT_NEAR(chamfer_squared(d), cd_sq, 1e-9);
  EXPECT_NEAR(chamfer_squared(d), 3.479, 5e-4);
  EXPECT_NEAR(chamfer_plain(d), 4.5 / 4.0 + 2.5 / 3.0, 1e-9);
  EXPECT_NEAR(chamfer_plain(d), 1.958, 5e-4);
  // F10: p1 = 2/4, p2 = 2/3. F5: 0.5 is not < 0.5, so p1 = 1/4, p2 = 1/3.
  EXPECT_NEAR(100 * f_score(d, 1.0), 57.14, 5e-3);
  EXPECT_NEAR(100 * f_score(d, 0.5), 28.57, 5e-3);
  EXPECT_NEAR(f_score(d, 0.5), 2 * 0.25 * (1 / 3.0) / (0.25 + 1 / 3.0 + 1e-7), 1e-12);
}

TEST(Metrics, KdTreeMatchesBruteForce) {
  const PointSet a = random_points(700, 1, 5.0), b = random_points(513, 2, 4.0);
  const Eigen::Vector3d offset(0.3, -0.7, 1.1);
  const NearestNeighbours tree(b);
  std::vector<uint32_t> idx;
  const std::vector<double> got = tree.distances(a, offset, &idx);
  ASSERT_EQ(got.size(), 700u);
  for (Eigen::Index i = 0; i < a.rows(); ++i) {
    const Eigen::RowVector3d q = a.row(i) + offset.transpose();
    double best = std::numeric_limits<double>::infinity();
    Eigen::Index best_j = -1;
    for (Eigen::Index j = 0; j < b.rows(); ++j) {
      const double dd = (b.row(j) - q).norm();
      if (dd < best) best = dd, best_j = j;
    }
    ASSERT_NEAR(got[static_cast<size_t>(i)], best, 1e-12) << "query " << i;
    ASSERT_EQ(idx[static_cast<size_t>(i)], static_cast<uint32_t>(best_j)) << "query " << i;
  }
}

TEST(Metrics, OffsetEqualsTranslatingThePrediction) {
  const PointSet p = random_points(300, 3, 3.0), g = random_points(400, 4, 3.0);
  const Eigen::Vector3d o(1.5, 0.2, -0.4);
  PointSet shifted = p.rowwise() + o.transpose();
  const ChamferDistances want = chamfer_distances(shifted, g);
  const ChamferDistances got = chamfer_distances(NearestNeighbours(p), NearestNeighbours(g), o);
  ASSERT_EQ(got.gt_to_pred.size(), want.gt_to_pred.size());
  ASSERT_EQ(got.pred_to_gt.size(), want.pred_to_gt.size());
  for (size_t j = 0; j < want.gt_to_pred.size(); ++j) EXPECT_NEAR(got.gt_to_pred[j], want.gt_to_pred[j], 1e-12);
  for (size_t i = 0; i < want.pred_to_gt.size(); ++i) EXPECT_NEAR(got.pred_to_gt[i], want.pred_to_gt[i], 1e-12);
}

TEST(Metrics, SelfIsZeroAndFullScore) {
  const PointSet p = random_points(1000, 5, 6.0);
  const ChamferDistances d = chamfer_distances(p, p);
  EXPECT_EQ(chamfer_squared(d), 0.0);
  EXPECT_EQ(chamfer_plain(d), 0.0);
  EXPECT_NEAR(100 * f_score(d, 1.0), 100.0, 1e-4);
  EXPECT_NEAR(100 * f_score(d, 0.5), 100.0, 1e-4);
}

// A 1 cm grid translated by delta < 0.5 cm: every point's nearest neighbour is its own copy at delta
// (any other is at least 1 - delta away), so CD = 2·delta², the plain variant 2·delta.
TEST(Metrics, TranslatedGridHasAnalyticValue) {
  PointSet g(8 * 7 * 6, 3);
  Eigen::Index n = 0;
  for (int x = 0; x < 8; ++x)
    for (int y = 0; y < 7; ++y)
      for (int z = 0; z < 6; ++z) g.row(n++) << x, y, z;
  const Eigen::RowVector3d delta(0.18, -0.24, 0.0);  // |delta| = 0.3 cm
  PointSet p = g.rowwise() + delta;
  const ChamferDistances d = chamfer_distances(p, g);
  const double len = std::sqrt(0.18 * 0.18 + 0.24 * 0.24);
  EXPECT_NEAR(chamfer_squared(d), 2 * len * len, 1e-12);
  EXPECT_NEAR(chamfer_plain(d), 2 * len, 1e-12);
  EXPECT_NEAR(f_score(d, 1.0), 2.0 / (2.0 + 1e-7), 1e-12);
  EXPECT_EQ(f_score(d, 0.3 - 1e-9), 0.0);  // strict: nothing is closer than 0.3
  EXPECT_NEAR(f_score(d, 0.3 + 1e-9), 2.0 / (2.0 + 1e-7), 1e-12);
}

TEST(Metrics, OnePointEach) {
  const ChamferDistances d = chamfer_distances(make({{1, 2, 3}}), make({{1, 2, 5}}));
  EXPECT_DOUBLE_EQ(chamfer_squared(d), 8.0);
  EXPECT_DOUBLE_EQ(chamfer_plain(d), 4.0);
  EXPECT_EQ(f_score(d, 2.0), 0.0);
  EXPECT_NEAR(f_score(d, 2.1), 1.0, 1e-6);
}

TEST(Metrics, EmptyAndNonFiniteAreRejected) {
  const PointSet empty(0, 3);
  const PointSet one = make({{0, 0, 0}});
  EXPECT_EQ(error_of([&] { chamfer_distances(empty, one); }), "prediction is empty (0 points), expected at least 1");
  EXPECT_EQ(error_of([&] { chamfer_distances(one, empty); }), "truth is empty (0 points), expected at least 1");
  PointSet bad = make({{0, 0, 0}, {1, std::nan(""), 0}});
  const std::string msg = error_of([&] { chamfer_distances(one, bad); });
  EXPECT_NE(msg.find("truth: point 1 is (1, nan, 0)"), std::string::npos) << msg;
  bad(1, 1) = std::numeric_limits<double>::infinity();
  EXPECT_NE(error_of([&] { NearestNeighbours t(bad, "object"); }).find("object: point 1"), std::string::npos);
  EXPECT_NE(error_of([&] { chamfer_squared(ChamferDistances{}); }).find("expected both > 0"), std::string::npos);
  const ChamferDistances d = chamfer_distances(one, one);
  EXPECT_NE(error_of([&] { f_score(d, 0.0); }).find("threshold is 0"), std::string::npos);
  EXPECT_NE(error_of([&] { f_score(d, std::nan("")); }).find("threshold"), std::string::npos);
}

TEST(Metrics, SamplingIsSeededUniqueAndOrdered) {
  PointSet p(5000, 3);
  for (Eigen::Index i = 0; i < p.rows(); ++i) p.row(i) << static_cast<double>(i), 0, 0;  // x = row id
  const PointSet a = sample_points(p, 3000, 7), b = sample_points(p, 3000, 7), c = sample_points(p, 3000, 8);
  ASSERT_EQ(a.rows(), 3000);
  EXPECT_TRUE(a == b);
  EXPECT_FALSE(a == c);
  std::set<double> ids;
  for (Eigen::Index i = 0; i < a.rows(); ++i) {
    ids.insert(a(i, 0));
    if (i > 0) {
      EXPECT_LT(a(i - 1, 0), a(i, 0)) << "rows keep their order";
    }
  }
  EXPECT_EQ(ids.size(), 3000u);
  // Roughly uniform: each half of the ids holds about half the sample (binomial sd ~ 27).
  const auto low = std::count_if(ids.begin(), ids.end(), [](double x) { return x < 2500; });
  EXPECT_NEAR(static_cast<double>(low), 1500.0, 150.0);
  EXPECT_TRUE(sample_points(p.topRows(10), 3000, 7) == p.topRows(10));
  EXPECT_EQ(sample_points(p, 0, 7).rows(), 0);
}

}  // namespace
}  // namespace handsplat::eval
