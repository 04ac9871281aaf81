// Tests of eval/evaluation.hpp: the worked example through evaluate(), hand-relative invariance, the
// analytic CD_h of a shifted wrist, MPJPE by hand, missing hands scored as absent, the object-shape
// metrics of a re-posed copy, the JSON keys, the table, and input errors.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <random>
#include <set>
#include <stdexcept>
#include <string>

#include "handsplat/eval/evaluation.hpp"
#include "support/error_of.hpp"

namespace handsplat::eval {
namespace {

using handsplat::test::error_of;

// Joints with the wrist at `wrist` and the other 20 at fixed offsets (a plausible hand spread, metres).
Joints21 joints_at(const Eigen::RowVector3d& wrist) {
  Joints21 j;
  for (int k = 0; k < 21; ++k) j.row(k) = wrist + Eigen::RowVector3d(0.004 * k, 0.002 * (k % 5), -0.001 * (k % 3));
  return j;
}

// A 1 cm grid (in metres) of 6 x 5 x 4 points near the hands.
PointSet grid_object() {
  PointSet p(6 * 5 * 4, 3);
  Eigen::Index n = 0;
  for (int x = 0; x < 6; ++x)
    for (int y = 0; y < 5; ++y)
      for (int z = 0; z < 4; ++z) p.row(n++) << 0.1 + 0.01 * x, 0.01 * y, 0.5 + 0.01 * z;
  return p;
}

// An asymmetric blob of n points, metres (about 8 x 5 x 3 cm).
PointSet blob(int n, uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g(0, 1);
  PointSet p(n, 3);
  for (int i = 0; i < n; ++i) {
    Eigen::Vector3d u(g(rng), g(rng), g(rng));
    u.normalize();
    const double r = 1.0 + 0.3 * std::exp(-(u - Eigen::Vector3d(0.6, 0.64, 0.48)).squaredNorm() / 0.1);
    p.row(i) << 0.04 * r * u.x() * (1 + 0.2 * u.x()), 0.025 * r * u.y(), 0.015 * r * u.z();
  }
  return p;
}

FrameGeometry frame(PointSet object, std::optional<Joints21> right, std::optional<Joints21> left) {
  FrameGeometry f;
  f.object = std::move(object);
  f.right = std::move(right);
  f.left = std::move(left);
  return f;
}

TEST(Evaluation, WorkedExampleByHand) {
  const Eigen::RowVector3d root(0.10, 0, 0.50);
  PointSet pred(3, 3), gt(4, 3);
  pred << 0.12, 0, 0.50, 0.14, 0, 0.50, 0.12, 0.02, 0.50;
  gt << 0.12, 0, 0.505, 0.14, 0, 0.50, 0.12, 0.02, 0.52, 0.16, 0, 0.50;
  const Evaluation ev =
      evaluate({frame(pred, joints_at(root), joints_at(root))}, {frame(gt, joints_at(root), joints_at(root))});
  const double cd_sq = (0.25 + 4 + 4) / 4.0 + 4.25 / 3.0;  // d1 = (0.5, 0, 2, 2), d2 = (0.5, 0, 2) cm
  ASSERT_TRUE(ev.cd_h && ev.cd_h_right && ev.cd_h_left && ev.cd_h_cm && ev.mpjpe);
  EXPECT_NEAR(*ev.cd_h, cd_sq, 1e-9);
  EXPECT_NEAR(*ev.cd_h, 3.479, 5e-4);
  EXPECT_NEAR(*ev.cd_h_right, cd_sq, 1e-9);
  EXPECT_NEAR(*ev.cd_h_left, cd_sq, 1e-9);
  EXPECT_NEAR(*ev.cd_h_cm, 1.958, 5e-4);
  EXPECT_NEAR(*ev.mpjpe, 0.0, 1e-9);
  ASSERT_EQ(ev.frames.size(), 1u);
  EXPECT_EQ(ev.frames[0].frame, 0);
  EXPECT_TRUE(ev.warnings.empty());
  ASSERT_TRUE(ev.cd && ev.f5 && ev.f10);
  // The object's shape after HOLD's similarity ICP of the 3 predicted onto the 4 true points: ICP has no
  // closed form here, so CD is the value it converges to from its seeded starts (1.0094 cm², measured),
  // to a relative 1e-6; the F-scores are counts: at 0.5 cm 2 of 3 predicted and 2 of 4 true points have
  // a partner, F = 4/7; at 1 cm 3 of 3 and 3 of 4, F = 6/7 (in percent).
  EXPECT_NEAR(*ev.cd, 1.00943841, 1e-6 * 1.00943841);
  EXPECT_NEAR(*ev.f5, 100.0 * 4 / 7, 1e-4);
  EXPECT_NEAR(*ev.f10, 100.0 * 6 / 7, 1e-4);
}

// CD_h is relative to the wrist: moving object and hand together changes nothing; moving the wrist
// alone by delta shifts the hand-relative object by -delta, so on the 1 cm grid CD = 2·|delta|² (cm²).
TEST(Evaluation, HandRelativeChamferIsAnalytic) {
  const Eigen::RowVector3d wrist(0.08, 0.01, 0.52), move(0.05, -0.02, 0.1);
  const PointSet g = grid_object();
  PointSet moved = g.rowwise() + move;
  const Eigen::RowVector3d delta(0.0018, 0, -0.0024);  // 0.3 cm
  const Evaluation ev = evaluate({frame(moved, joints_at(wrist + move), joints_at(wrist + move + delta))},
                                 {frame(g, joints_at(wrist), joints_at(wrist))});
  EXPECT_NEAR(*ev.cd_h_right, 0.0, 1e-18);
  EXPECT_NEAR(*ev.cd_h_left, 2 * 0.3 * 0.3, 1e-9);
  EXPECT_NEAR(*ev.cd_h, 0.3 * 0.3, 1e-9);             // mean of right (0) and left
  EXPECT_NEAR(*ev.cd_h_cm, (0 + 2 * 0.3) / 2, 1e-9);  // non-squared: 2·|delta| for the left
  EXPECT_NEAR(*ev.mpjpe, 0.0, 1e-9);                  // rigidly moved joints are root-relative equal
}

TEST(Evaluation, MpjpeIsRootRelativeMillimetres) {
  const Eigen::RowVector3d wrist(0.1, 0, 0.5);
  Joints21 p = joints_at(wrist + Eigen::RowVector3d(0.3, 0.3, 0.3));    // global offset does not count
  p.bottomRows(20).rowwise() += Eigen::RowVector3d(0.0012, 0.0016, 0);  // 2 mm on the 20 non-root joints
  const PointSet g = grid_object();
  const Evaluation ev = evaluate({frame(g, p, std::nullopt)}, {frame(g, joints_at(wrist), std::nullopt)});
  EXPECT_NEAR(*ev.mpjpe, 2.0 * 20.0 / 21.0, 1e-9);
  EXPECT_NEAR(*ev.frames[0].mpjpe_right, 2.0 * 20.0 / 21.0, 1e-9);
  EXPECT_FALSE(ev.frames[0].mpjpe_left);
  EXPECT_FALSE(ev.cd_h_left);  // a one-hand sequence has no left value, and no warning about it
  EXPECT_TRUE(ev.warnings.empty());
}

TEST(Evaluation, MissingHandIsAbsentNotZero) {
  const Eigen::RowVector3d wrist(0.1, 0, 0.5), delta(0.003, 0, 0);
  const PointSet g = grid_object();
  std::vector<FrameGeometry> pred, gt;
  for (int t = 0; t < 3; ++t) {
    // Left wrist off by 0.3 cm in every predicted frame (CD 0.18 cm²), right exact; frame 1 loses its left.
    pred.push_back(frame(g, joints_at(wrist), t == 1 ? std::nullopt : std::optional(joints_at(wrist + delta))));
    gt.push_back(frame(g, joints_at(wrist), joints_at(wrist)));
    gt.back().frame_id = 10 + t;
  }
  const Evaluation ev = evaluate(pred, gt);
  ASSERT_EQ(ev.frames.size(), 3u);
  EXPECT_EQ(ev.frames[1].frame, 11);
  EXPECT_FALSE(ev.frames[1].cd_h_left);
  EXPECT_NEAR(*ev.frames[1].cd_h, 0.0, 1e-18);  // only the right hand is scored there
  EXPECT_NEAR(*ev.frames[0].cd_h, 0.09, 1e-9);
  EXPECT_NEAR(*ev.cd_h_left, 0.18, 1e-9);  // over the 2 frames that have it, not 3
  EXPECT_NEAR(*ev.cd_h, (0.09 + 0 + 0.09) / 3, 1e-9);
  ASSERT_EQ(ev.warnings.size(), 1u);
  EXPECT_EQ(ev.warnings[0], "left hand: missing from the prediction in 1 of 3 frames (scored as absent)");
  const nlohmann::json j = to_json(ev);
  EXPECT_TRUE(j["frames"][1]["cd_h_left"].is_null());
  EXPECT_EQ(j["frames"][1]["frame"], 11);
}

TEST(Evaluation, NoScoredHandLeavesHandMetricsAbsent) {
  const PointSet g = grid_object();
  const Evaluation ev = evaluate({frame(g, std::nullopt, std::nullopt)},
                                 {frame(g, joints_at(Eigen::RowVector3d(0.1, 0, 0.5)), std::nullopt)});
  EXPECT_FALSE(ev.cd_h);
  EXPECT_FALSE(ev.cd_h_cm);
  EXPECT_FALSE(ev.mpjpe);
  ASSERT_EQ(ev.warnings.size(), 2u);
  EXPECT_EQ(ev.warnings[0], "right hand: missing from the prediction in 1 of 1 frames (scored as absent)");
  EXPECT_NE(ev.warnings[1].find("no frame has a hand in both"), std::string::npos);
  const nlohmann::json j = to_json(ev);
  EXPECT_TRUE(j["cd_h"].is_null());
  EXPECT_TRUE(j["mpjpe"].is_null());
  EXPECT_TRUE(j["cd"].is_number());
}

// A hands-only truth: MPJPE is scored, everything that needs the object is absent, with warnings.
TEST(Evaluation, TruthWithoutObjectScoresHandsOnly) {
  const Joints21 j = joints_at(Eigen::RowVector3d(0.1, 0, 0.5));
  Joints21 p = j;
  p.row(4) += Eigen::RowVector3d(0.0021, 0, 0);  // 2.1 mm on one joint
  FrameGeometry truth = frame(PointSet(0, 3), j, std::nullopt);
  truth.has_object = false;
  const Evaluation ev = evaluate({frame(grid_object(), p, std::nullopt)}, {truth});
  EXPECT_NEAR(*ev.mpjpe, 2.1 / 21, 1e-9);
  EXPECT_FALSE(ev.cd_h);
  EXPECT_FALSE(ev.cd_h_right);
  EXPECT_FALSE(ev.cd);
  EXPECT_FALSE(ev.f10);
  ASSERT_EQ(ev.warnings.size(), 2u);
  EXPECT_EQ(ev.warnings[0], "object: not in the truth in 1 of 1 frames (CD_h not scored there)");
  EXPECT_EQ(ev.warnings[1], "the first frame lacks an object on one side: CD, F5 and F10 are absent");
  EXPECT_TRUE(to_json(ev)["cd"].is_null());
}

// The object-shape metrics ignore pose and scale: a re-posed, rescaled copy scores CD 0 and F10 100 %.
TEST(Evaluation, ObjectShapeOfRePosedCopyIsPerfect) {
  const PointSet shape = blob(1500, 3);
  const Eigen::Matrix3d r = Eigen::AngleAxisd(2.1, Eigen::Vector3d(0.2, -0.5, 0.8).normalized()).toRotationMatrix();
  PointSet pred = (1.3 * (shape * r.transpose())).rowwise() + Eigen::RowVector3d(0.1, -0.05, 0.6);
  PointSet gt = shape.rowwise() + Eigen::RowVector3d(0.0, 0.0, 0.5);
  const Evaluation ev = evaluate({frame(pred, std::nullopt, std::nullopt)}, {frame(gt, std::nullopt, std::nullopt)});
  EXPECT_LT(*ev.cd, 1e-10);
  EXPECT_NEAR(*ev.f10, 100.0, 1e-4);
  EXPECT_NEAR(*ev.f5, 100.0, 1e-4);
  EXPECT_NEAR(ev.object_alignment.scale, 1 / 1.3, 1e-6);
}

// More object points than CD_h samples: identical sets draw identical subsets, so CD_h stays 0.
TEST(Evaluation, SampledCdhOfIdenticalSetsIsZero) {
  const PointSet o = blob(5000, 4).rowwise() + Eigen::RowVector3d(0.1, 0, 0.5);
  const Joints21 j = joints_at(Eigen::RowVector3d(0.12, 0.01, 0.48));
  const Evaluation ev = evaluate({frame(o, j, j)}, {frame(o, j, j)});
  EXPECT_EQ(*ev.cd_h, 0.0);
  EXPECT_EQ(*ev.cd_h_cm, 0.0);
  EXPECT_LT(*ev.cd, 1e-10);
}

TEST(Evaluation, JsonHasExactlyTheIssueKeys) {
  const PointSet g = grid_object();
  const Joints21 j = joints_at(Eigen::RowVector3d(0.1, 0, 0.5));
  const nlohmann::json out = to_json(evaluate({frame(g, j, j), frame(g, j, j)}, {frame(g, j, j), frame(g, j, j)}));
  std::set<std::string> keys;
  for (const auto& [k, v] : out.items()) keys.insert(k);
  EXPECT_EQ(keys, (std::set<std::string>{"cd_h", "cd_h_left", "cd_h_right", "cd_h_cm", "cd", "f5", "f10", "mpjpe",
                                         "frames"}));
  ASSERT_EQ(out["frames"].size(), 2u);
  std::set<std::string> frame_keys;
  for (const auto& [k, v] : out["frames"][1].items()) frame_keys.insert(k);
  EXPECT_EQ(frame_keys, (std::set<std::string>{"frame", "cd_h", "cd_h_right", "cd_h_left", "cd_h_cm", "mpjpe",
                                               "mpjpe_right", "mpjpe_left"}));
  EXPECT_EQ(out["frames"][1]["frame"], 1);
  EXPECT_EQ(out["cd_h"], 0.0);
  EXPECT_NEAR(out["f10"].get<double>(), 100.0, 1e-4);
}

TEST(Evaluation, TableNamesEveryMetric) {
  const PointSet g = grid_object();
  const Joints21 j = joints_at(Eigen::RowVector3d(0.1, 0, 0.5));
  const std::string t = format_table(evaluate({frame(g, j, std::nullopt)}, {frame(g, j, j)}), "demo");
  for (const char* s : {"demo\n", "CD_h ", "CD_h right", "CD_h left", "CD_h plain", "CD ", "F5", "F10", "MPJPE", "cm^2",
                        "mm", "1 of 1 frames scored", "warning: left hand: missing from the prediction"})
    EXPECT_NE(t.find(s), std::string::npos) << "missing '" << s << "' in\n" << t;
}

TEST(Evaluation, BadInputIsReportedClearly) {
  const PointSet g = grid_object();
  const Joints21 j = joints_at(Eigen::RowVector3d(0.1, 0, 0.5));
  EXPECT_EQ(error_of([&] { evaluate({}, {}); }), "evaluation: the truth has 0 frames, expected at least 1");
  EXPECT_EQ(error_of([&] {
              evaluate({frame(g, j, j)}, {frame(g, j, j), frame(g, j, j)});
            }),
            "evaluation: the prediction has 1 frames and the truth 2, expected equal counts");
  EXPECT_EQ(error_of([&] {
              evaluate({frame(g, j, j), frame(PointSet(0, 3), j, j)}, {frame(g, j, j), frame(g, j, j)});
            }),
            "prediction frame 1: object is empty (0 points), expected at least 1");
  EXPECT_EQ(error_of([&] { evaluate({frame(g, j, j)}, {frame(PointSet(0, 3), j, j)}); }),
            "truth frame 0: object is empty (0 points), expected at least 1");
  Joints21 bad = j;
  bad(5, 2) = std::nan("");
  EXPECT_EQ(error_of([&] { evaluate({frame(g, j, bad)}, {frame(g, j, j)}); }),
            "prediction frame 0: left hand joints contain a non-finite value");
  PointSet bad_object = g;
  bad_object(3, 0) = INFINITY;
  EXPECT_NE(
      error_of([&] { evaluate({frame(g, j, j)}, {frame(bad_object, j, j)}); }).find("truth frame 0: object: point 3"),
      std::string::npos);
}

}  // namespace
}  // namespace handsplat::eval
