// The bundled procedural hand (data/models/procedural_{right,left}, made by tools/make_hand_model.py): a
// closed, consistently oriented surface without degenerate faces, real-world size, meaningful shape
// directions, smooth normalised weights, and the left model as the exact mirror of the right.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <map>

#include "handsplat/models/hand_model.hpp"
#include "models/hand_test_util.hpp"

namespace {

using namespace handsplat::models;
using handsplat::test::procedural_hand;
using handsplat::test::random_params;

class ProceduralHand : public ::testing::TestWithParam<bool> {};

TEST_P(ProceduralHand, SurfaceIsClosedOrientedAndNonDegenerate) {
  const HandModel m = procedural_hand(GetParam());
  const auto& v = m.data().v_template;
  const auto& f = m.data().faces;
  EXPECT_GE(m.num_vertices(), 800);
  EXPECT_LE(m.num_vertices(), 1300);
  std::map<std::pair<int, int>, int> directed;
  double volume = 0, min_area = 1e9;
  for (int i = 0; i < m.num_faces(); ++i) {
    const int a = f(i, 0), b = f(i, 1), c = f(i, 2);
    ASSERT_TRUE(a != b && b != c && a != c) << "face " << i << " repeats a vertex";
    for (auto e : {std::pair{a, b}, std::pair{b, c}, std::pair{c, a}}) ++directed[e];
    const Eigen::Vector3d pa = v.row(a), pb = v.row(b), pc = v.row(c);
    min_area = std::min(min_area, 0.5 * (pb - pa).cross(pc - pa).norm());
    volume += pa.dot(pb.cross(pc)) / 6;
  }
  // Closed and consistently oriented: each directed edge once, and its reverse once (two faces per edge).
  for (const auto& [e, n] : directed) {
    ASSERT_EQ(n, 1) << "edge " << e.first << "-" << e.second << " used twice in the same direction";
    ASSERT_EQ(directed.count({e.second, e.first}), 1u) << "edge " << e.first << "-" << e.second << " is a border";
  }
  // Euler characteristic of a sphere: V - E + F = 2.
  EXPECT_EQ(m.num_vertices() - static_cast<int>(directed.size()) / 2 + m.num_faces(), 2);
  EXPECT_GT(min_area, 1e-7) << "smallest face (m²)";
  EXPECT_GT(volume, 0) << "faces wind counter-clockwise seen from outside";
  EXPECT_GT(volume, 1e-4) << "a hand is a few hundred cm³";
  EXPECT_LT(volume, 1e-3);
}

TEST_P(ProceduralHand, RealWorldSizeAndMeanPose) {
  HandModel m = procedural_hand(GetParam());
  const double side = GetParam() ? 1.0 : -1.0;
  m.set_flat_hand_mean(true);
  const HandOutput flat = m.forward(HandParams{});
  const double length = (flat.joints21.row(18) - flat.joints21.row(0)).norm();  // wrist to middle tip
  EXPECT_GT(length, 0.18);
  EXPECT_LT(length, 0.19);
  // Fingers point along -x for the right hand (+x for the left), the thumb is on the +z side.
  EXPECT_LT(side * flat.joints21(18, 0), -0.15);
  EXPECT_GT(flat.joints21(16, 2), flat.joints21(17, 2));
  EXPECT_GT(flat.joints21(17, 2), flat.joints21(20, 2)) << "index on the thumb side, pinky opposite";
  // hands_mean curls every fingertip toward the palm (-y).
  m.set_flat_hand_mean(false);
  const HandOutput curled = m.forward(HandParams{});
  for (int t = 16; t < 21; ++t) EXPECT_LT(curled.joints21(t, 1), flat.joints21(t, 1) - 0.003) << kJointNames[t];
  // Weights: non-negative rows summing to one; every joint drives some vertex mostly.
  const auto& w = m.data().weights;
  EXPECT_GE(w.minCoeff(), 0.0);
  EXPECT_LT((w.rowwise().sum().array() - 1).abs().maxCoeff(), 1e-5);
  for (int k = 0; k < kNumJoints; ++k) EXPECT_GT(w.col(k).maxCoeff(), 0.5) << kJointNames[k];
}

TEST_P(ProceduralHand, ShapeDirectionsDoWhatTheDocsSay) {
  HandModel m = procedural_hand(GetParam());
  m.set_flat_hand_mean(true);
  auto joints = [&](int i, double b) {
    HandParams p;
    p.shape(i) = b;
    return m.forward(p).joints21;
  };
  auto dist = [](const auto& j, int a, int b) { return (j.row(a) - j.row(b)).norm(); };
  const auto j0 = joints(0, 0);
  EXPECT_NEAR(dist(joints(0, 1), 0, 18) / dist(j0, 0, 18), 1.05, 1e-3) << "size: +5%";
  EXPECT_GT(dist(joints(1, 1), 1, 7), 1.04 * dist(j0, 1, 7)) << "palm width: index1 to pinky1";
  EXPECT_GT(dist(joints(2, 1), 0, 4), 1.04 * dist(j0, 0, 4)) << "palm length: wrist to middle1";
  const int finger_tip[5] = {16, 17, 18, 19, 20}, finger_base[5] = {14, 1, 4, 10, 7};
  for (int f = 0; f < 5; ++f) {
    const auto jf = joints(3 + f, 1);
    for (int g = 0; g < 5; ++g) {
      const double ratio = dist(jf, finger_tip[g], finger_base[g]) / dist(j0, finger_tip[g], finger_base[g]);
      if (g == f) {
        EXPECT_GT(ratio, 1.04) << "length direction " << 3 + f;
      } else {
        EXPECT_NEAR(ratio, 1.0, 1e-6) << "length direction " << 3 + f << " moves finger " << g;
      }
    }
  }
  // Thickness: the middle phalanx of the middle finger gets ~10% fatter, its joints stay put.
  HandParams thick;
  thick.shape(8) = 1;
  const auto vt = m.forward(thick).vertices;
  const Eigen::RowVector3d a = j0.row(5), axis = (j0.row(6) - j0.row(5)).normalized();
  double r0 = 0, r1 = 0;
  int n = 0;
  for (int v = 0; v < m.num_vertices(); ++v) {
    if (m.data().weights(v, 5) < 0.6) continue;
    auto radius = [&](const Eigen::RowVector3d& x) { return ((x - a) - (x - a).dot(axis) * axis).norm(); };
    r0 += radius(m.data().v_template.row(v));
    r1 += radius(vt.row(v));
    ++n;
  }
  ASSERT_GT(n, 5);
  EXPECT_NEAR(r1 / r0, 1.10, 0.02);
  EXPECT_LT(std::abs(dist(joints(8, 1), 5, 4) - dist(j0, 5, 4)), 1e-4);
  // Thumb spread: the angle between the thumb and the index finger opens.
  auto angle = [](const auto& j) {
    const Eigen::Vector3d t = (j.row(16) - j.row(13)).transpose().normalized();
    const Eigen::Vector3d i = (j.row(17) - j.row(1)).transpose().normalized();
    return std::acos(t.dot(i));
  };
  EXPECT_GT(angle(joints(9, 1)), angle(j0) + 0.1);
}

INSTANTIATE_TEST_SUITE_P(Sides, ProceduralHand, ::testing::Values(true, false),
                         [](const auto& info) { return info.param ? "right" : "left"; });

TEST(ProceduralHand, LeftIsTheMirrorOfRight) {
  const HandModel right = procedural_hand(true), left = procedural_hand(false);
  ASSERT_EQ(right.num_vertices(), left.num_vertices());
  ASSERT_EQ(right.data().fingertip_ids, left.data().fingertip_ids);
  const Eigen::Matrix3d M = Eigen::Vector3d(-1, 1, 1).asDiagonal();
  Eigen::Matrix4d M4 = Eigen::Matrix4d::Identity();
  M4(0, 0) = -1;
  std::mt19937 rng(77);
  // float32 storage of both files: agreement to float precision of centimetre-scale values.
  constexpr double kTol = 1e-6;
  for (bool flat : {false, true}) {
    HandModel r = right, l = left;
    r.set_flat_hand_mean(flat);
    l.set_flat_hand_mean(flat);
    for (int t = 0; t < 3; ++t) {
      const HandParams p = random_params(rng, 0.8);
      const HandOutput o_r = r.forward(p), o_l = l.forward(mirror_hand_params(p));
      EXPECT_LT((o_l.vertices - o_r.vertices * M).cwiseAbs().maxCoeff(), kTol) << "flat " << flat;
      EXPECT_LT((o_l.joints21 - o_r.joints21 * M).cwiseAbs().maxCoeff(), kTol) << "flat " << flat;
      for (int k = 0; k < kNumJoints; ++k)
        EXPECT_LT((o_l.transform(k) - M4 * o_r.transform(k) * M4).cwiseAbs().maxCoeff(), kTol) << "A_" << k;
    }
  }
  // The faces are the right hand's with the winding reversed.
  for (int i = 0; i < right.num_faces(); ++i)
    EXPECT_EQ(left.data().faces.row(i), right.data().faces.row(i).reverse()) << "face " << i;
}

}  // namespace
