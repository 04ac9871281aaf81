// The depth-order term (host/ops/loss/depth_order_loss.cpp) against a brute-force reference written
// here cell by cell (every point tested against every cell), its gradient against central finite
// differences of a rigid shift of the hand (what Γ does) in a camera that is not the world's, the
// nearest candidate of a cell alone counting, exactly zero for a hand in front (behind, in the reverse
// order), empty inputs, and bad input refused by name; each in both orders.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include "handsplat/ops/loss/depth_order_loss.hpp"

namespace handsplat::ops {
namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();

raster::Camera test_camera(bool rotated) {
  raster::Camera c;
  c.width = 37;  // not a multiple of any cell size used here
  c.height = 29;
  c.fx = 40, c.fy = 42, c.cx = 18.3, c.cy = 14.1;
  if (rotated) {
    c.world_to_camera.topLeftCorner<3, 3>() =
        Eigen::AngleAxisd(0.3, Eigen::Vector3d(0.2, -1, 0.4).normalized()).matrix();
    c.world_to_camera.topRightCorner<3, 1>() = Eigen::Vector3d(0.05, -0.02, 0.1);
  }
  return c;
}

// Points at camera-space position `cam` for the camera, in its world frame.
void add_point(const raster::Camera& c, const Eigen::Vector3d& cam, std::vector<float>& pts) {
  const Eigen::Vector3d w = c.rotation().transpose() * (cam - c.translation());
  for (int k = 0; k < 3; ++k) pts.push_back(static_cast<float>(w[k]));
}

struct Scene {
  raster::Camera camera;
  std::vector<uint8_t> mask;
  std::vector<float> depth;
  DepthOrderInput input() const { return {points, mask, depth}; }
  std::vector<float> points;
};

// A hand-like cloud around z = 0.5, a random blob mask, and the object covering a rectangle of the image:
// over most of it a surface nearer than the hand (tilted), over the rest one further away; `flipped`
// swaps the two, so that in the reverse order (behind) most of the cells are out of order too.
Scene random_scene(unsigned seed, bool rotated, bool flipped = false) {
  Scene s;
  s.camera = test_camera(rotated);
  const int W = s.camera.width, H = s.camera.height;
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1, 1);
  s.mask.assign(static_cast<size_t>(W) * H, 0);
  s.depth.assign(static_cast<size_t>(W) * H, kInf);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const double dx = (x - 17.0) / 12, dy = (y - 15.0) / 10;
      s.mask[y * W + x] = dx * dx + dy * dy + 0.3 * u(rng) < 1.0;
      if (x >= 6 && x < 33 && y >= 3 && y < 26)
        s.depth[y * W + x] = static_cast<float>(flipped ? (x < 26 ? 0.56 + 0.001 * y : 0.4 + 0.001 * x)
                                                        : (x < 26 ? 0.44 + 0.001 * y : 0.6 - 0.001 * x));
    }
  for (int i = 0; i < 600; ++i) add_point(s.camera, {0.2 * u(rng), 0.15 * u(rng), 0.5 + 0.04 * u(rng)}, s.points);
  add_point(s.camera, {0.0, 0.0, -0.3}, s.points);  // behind the camera
  add_point(s.camera, {3.0, 0.0, 0.5}, s.points);   // off the image
  return s;
}

// The definition, cell by cell.
double reference_value(const raster::Camera& c, const DepthOrderInput& in, const DepthOrderOptions& o) {
  const int W = c.width, H = c.height;
  std::vector<double> gaps;  // one per cell of C
  for (int cy = 0; cy * o.cell < H; ++cy)
    for (int cx = 0; cx * o.cell < W; ++cx) {
      double best = std::numeric_limits<double>::infinity(), gap = 0;  // nearest depth, its shortfall
      for (size_t i = 0; i * 3 < in.points.size(); ++i) {
        const Eigen::Vector3d x =
            c.rotation() * Eigen::Vector3d(in.points[i * 3], in.points[i * 3 + 1], in.points[i * 3 + 2]) +
            c.translation();
        if (x.z() <= c.near) continue;
        const double u = c.fx * x.x() / x.z() + c.cx, v = c.fy * x.y() / x.z() + c.cy;
        if (u < 0 || v < 0 || u >= W || v >= H) continue;
        const int px = static_cast<int>(std::floor(u)), py = static_cast<int>(std::floor(v));
        if (px / o.cell != cx || py / o.cell != cy) continue;
        const size_t p = static_cast<size_t>(py) * W + px;
        if (!in.mask[p] || !std::isfinite(in.object_depth[p])) continue;
        const double ahead = x.z() - in.object_depth[p];
        if (x.z() < best) best = x.z(), gap = (o.behind ? -ahead : ahead) + o.margin;
      }
      if (std::isfinite(best)) gaps.push_back(gap);
    }
  if (gaps.empty()) return 0.0;
  std::sort(gaps.begin(), gaps.end());
  const size_t kept = static_cast<size_t>(std::ceil(o.keep * gaps.size() - 1e-9));
  double sum = 0;
  for (size_t k = 0; k < kept; ++k) sum += gaps[k] > 0 ? gaps[k] * gaps[k] : 0.0;
  return o.weight * sum / kept;
}

TEST(LossDepthOrder, MatchesBruteForceReference) {
  for (const bool behind : {false, true})
    for (const bool rotated : {false, true})
      for (const int cell : {1, 2, 5})
        for (const double margin : {0.0, 0.004})
          for (const double keep : {1.0, 0.8, 0.5}) {
            const Scene s = random_scene(11 + cell, rotated, behind);
            const DepthOrderOptions o{3.0, margin, cell, keep, behind};
            const auto r = depth_order_loss(s.camera, s.input(), o);
            const double ref = reference_value(s.camera, s.input(), o);
            ASSERT_GT(r.value, 0.0) << "the scene must put some of the kept cells behind the object";
            ASSERT_LT(r.out_of_order, r.cells) << "and part in front";
            // Both sum the same doubles from the same float inputs, in another order.
            EXPECT_NEAR(r.value, ref, 1e-12 * ref + 1e-300) << "cell " << cell << " margin " << margin << " keep "
                                                            << keep << " rotated " << rotated << " behind " << behind;
          }
}

// One point per cell, each at its pixel's centre, so that a shift of 1e-5 m (about 0.001 px) moves no
// point into another pixel: the value is then the smooth function the gradient describes.
Scene grid_scene(bool rotated) {
  Scene s;
  s.camera = test_camera(rotated);
  const int W = s.camera.width, H = s.camera.height;
  s.mask.assign(static_cast<size_t>(W) * H, 1);
  s.depth.assign(static_cast<size_t>(W) * H, 0.5f);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> dz(-0.03, 0.03);
  for (int py = 1; py < H; py += 2)
    for (int px = 1; px < W; px += 2) {
      const double z = 0.5 + dz(rng);
      add_point(s.camera, {(px + 0.5 - s.camera.cx) * z / s.camera.fx, (py + 0.5 - s.camera.cy) * z / s.camera.fy, z},
                s.points);
    }
  return s;
}

TEST(LossDepthOrder, RigidShiftGradientMatchesFiniteDifferences) {
  for (const bool rotated : {false, true}) {
    const Scene s = grid_scene(rotated);
    for (const double keep : {1.0, 0.5})
      for (const bool behind : {false, true}) {
        const DepthOrderOptions o{2.0, 0.001, 2, keep, behind};
        const auto r = depth_order_loss(s.camera, s.input(), o);
        ASSERT_GT(r.out_of_order, 10);
        const double h = 1e-5;
        for (int k = 0; k < 3; ++k) {
          double analytic = 0;
          for (size_t i = 0; i * 3 < r.points.size(); ++i) analytic += r.points[i * 3 + k];
          Scene plus = s, minus = s;
          for (size_t i = 0; i * 3 < s.points.size(); ++i) {
            plus.points[i * 3 + k] += static_cast<float>(h);
            minus.points[i * 3 + k] -= static_cast<float>(h);
          }
          const double fd =
              (depth_order_loss(s.camera, plus.input(), o).value - depth_order_loss(s.camera, minus.input(), o).value) /
              (2 * h);
          // The points are floats: the shift carries a rounding of up to 3e-8 m of 1e-5 (0.3 %).
          EXPECT_NEAR(analytic, fd, 5e-3 * std::abs(analytic) + 1e-9)
              << "axis " << k << " rotated " << rotated << " keep " << keep << " behind " << behind;
        }
      }
  }
}

TEST(LossDepthOrder, OnlyTheNearestCandidateOfACellCounts) {
  Scene s;
  s.camera = test_camera(false);
  const size_t pixels = static_cast<size_t>(s.camera.width) * s.camera.height;
  s.mask.assign(pixels, 1);
  s.depth.assign(pixels, 0.5f);
  const auto at = [&](double z) {
    add_point(s.camera, {(10.5 - s.camera.cx) * z / s.camera.fx, (7.5 - s.camera.cy) * z / s.camera.fy, z}, s.points);
  };
  at(0.52);  // the hand's surface seen at this pixel: 2 cm deeper than the object
  at(0.55);  // its far side, further behind: stands behind the first and feels nothing
  auto r = depth_order_loss(s.camera, s.input(), {1.0, 0.0, 1});
  EXPECT_EQ(r.cells, 1);
  EXPECT_NEAR(r.value, 0.02 * 0.02, 1e-8);
  EXPECT_EQ(r.points[0], 0.0);  // along the optical axis alone
  EXPECT_EQ(r.points[1], 0.0);
  EXPECT_NEAR(r.points[2], 2 * 0.02, 1e-6);
  EXPECT_EQ(r.points[5], 0.0);
  // With a point in front of the object in the same pixel, the surface seen is in front: nothing to do.
  at(0.45);
  r = depth_order_loss(s.camera, s.input(), {1.0, 0.0, 1});
  EXPECT_EQ(r.value, 0.0);
  for (double g : r.points) EXPECT_EQ(g, 0.0);
}

// Every point moved along its ray (the same pixels) to camera-space depth z.
void place_at_depth(Scene& s, double z) {
  for (size_t i = 0; i * 3 < s.points.size(); ++i) {
    Eigen::Vector3d x =
        s.camera.rotation() * Eigen::Vector3d(s.points[i * 3], s.points[i * 3 + 1], s.points[i * 3 + 2]) +
        s.camera.translation();
    x *= z / x.z();
    const Eigen::Vector3d w = s.camera.rotation().transpose() * (x - s.camera.translation());
    for (int k = 0; k < 3; ++k) s.points[i * 3 + k] = static_cast<float>(w[k]);
  }
}

TEST(LossDepthOrder, HandInFrontIsExactlyZeroAndTheMarginCounts) {
  Scene s = grid_scene(true);
  place_at_depth(s, 0.49);  // 1 cm in front of the object
  auto r = depth_order_loss(s.camera, s.input(), {5.0, 0.0, 2});
  EXPECT_GT(r.cells, 100);
  EXPECT_EQ(r.out_of_order, 0);
  EXPECT_EQ(r.value, 0.0);
  for (double g : r.points) EXPECT_EQ(g, 0.0);
  // A 2 cm margin asks for more than the 1 cm there is: every cell is short by 1 cm.
  r = depth_order_loss(s.camera, s.input(), {5.0, 0.02, 2});
  EXPECT_EQ(r.out_of_order, r.cells);
  EXPECT_NEAR(r.value, 5.0 * 0.01 * 0.01, 1e-8);
  EXPECT_NEAR(r.max_shortfall, 0.01, 1e-6);
  // The same hand must be behind where the frame shows the object over it: every cell is 1 cm short,
  // and the gradient pushes it away from the camera (+z in the camera frame).
  r = depth_order_loss(s.camera, s.input(), {5.0, 0.0, 2, 1.0, true});
  EXPECT_EQ(r.out_of_order, r.cells);
  EXPECT_NEAR(r.value, 5.0 * 0.01 * 0.01, 1e-8);
  Eigen::Vector3d v = Eigen::Vector3d::Zero();
  for (size_t i = 0; i * 3 < r.points.size(); ++i)
    v += Eigen::Vector3d(r.points[i * 3], r.points[i * 3 + 1], r.points[i * 3 + 2]);
  EXPECT_LT((s.camera.rotation() * v).z(), 0.0) << "descent moves the hand deeper";
  // 2 cm deeper than the object: behind, exactly zero.
  place_at_depth(s, 0.52);
  r = depth_order_loss(s.camera, s.input(), {5.0, 0.01, 2, 1.0, true});
  EXPECT_EQ(r.out_of_order, 0);
  EXPECT_EQ(r.value, 0.0);
  for (double g : r.points) EXPECT_EQ(g, 0.0);
}

// keep < 1 judges the hand as a whole: the cells most in front decide, the rest do not count.
TEST(LossDepthOrder, KeepLetsAFewCellsBehindGo) {
  Scene s = grid_scene(false);
  const size_t n = s.points.size() / 3;
  // Every point 1 cm in front of the object, then the first 30 % of them 2 cm behind it.
  for (size_t i = 0; i < n; ++i) {
    const double z = i < n * 3 / 10 ? 0.52 : 0.49, z0 = s.points[i * 3 + 2];
    for (int k = 0; k < 3; ++k) s.points[i * 3 + k] = static_cast<float>(s.points[i * 3 + k] * z / z0);
  }
  auto all = depth_order_loss(s.camera, s.input(), {1.0, 0.0, 2, 1.0});
  EXPECT_EQ(all.out_of_order, static_cast<int>(n * 3 / 10));
  EXPECT_NEAR(all.value, 0.3 * 0.02 * 0.02, 0.01 * 0.3 * 0.02 * 0.02);
  auto half = depth_order_loss(s.camera, s.input(), {1.0, 0.0, 2, 0.5});
  EXPECT_EQ(half.kept, (all.cells + 1) / 2);
  EXPECT_EQ(half.out_of_order, all.out_of_order);  // still counted, not penalised
  EXPECT_EQ(half.value, 0.0);
  for (double g : half.points) EXPECT_EQ(g, 0.0);
  // With the whole hand behind, the half nearest the object is pulled and the far half is not.
  for (size_t i = 0; i < n; ++i) {
    const double z = 0.52 + 0.01 * static_cast<double>(i) / n, z0 = s.points[i * 3 + 2];
    for (int k = 0; k < 3; ++k) s.points[i * 3 + k] = static_cast<float>(s.points[i * 3 + k] * z / z0);
  }
  half = depth_order_loss(s.camera, s.input(), {1.0, 0.0, 2, 0.5});
  EXPECT_EQ(half.out_of_order, half.cells);
  for (size_t i = 0; i < n; ++i) {
    if (i < static_cast<size_t>(half.kept))
      EXPECT_GT(half.points[i * 3 + 2], 0.0) << i;
    else
      EXPECT_EQ(half.points[i * 3 + 2], 0.0) << i;
  }
}

TEST(LossDepthOrder, EmptyInputsGiveZero) {
  Scene s = random_scene(1, false);
  Scene none = s;
  none.points.clear();
  auto r = depth_order_loss(s.camera, none.input(), {});
  EXPECT_EQ(r.value, 0.0);
  EXPECT_EQ(r.cells, 0);
  EXPECT_TRUE(r.points.empty());
  Scene hidden = s;  // the frame shows none of the hand
  std::fill(hidden.mask.begin(), hidden.mask.end(), 0);
  r = depth_order_loss(s.camera, hidden.input(), {});
  EXPECT_EQ(r.cells, 0);
  EXPECT_EQ(r.value, 0.0);
  Scene no_object = s;  // no object surface anywhere
  std::fill(no_object.depth.begin(), no_object.depth.end(), kInf);
  r = depth_order_loss(s.camera, no_object.input(), {});
  EXPECT_EQ(r.cells, 0);
  for (double g : r.points) EXPECT_EQ(g, 0.0);
  // A 1x1 image with one point.
  Scene one;
  one.camera = test_camera(false);
  one.camera.width = one.camera.height = 1;
  one.camera.cx = one.camera.cy = 0.5;
  one.mask = {1};
  one.depth = {0.4f};
  add_point(one.camera, {0, 0, 0.5}, one.points);
  r = depth_order_loss(one.camera, one.input(), {1.0, 0.0, 4});
  EXPECT_EQ(r.cells, 1);
  EXPECT_NEAR(r.value, 0.01, 1e-7);
}

void expect_refused(const raster::Camera& c, const DepthOrderInput& in, const DepthOrderOptions& o,
                    const std::string& field) {
  try {
    depth_order_loss(c, in, o);
    ADD_FAILURE() << "accepted bad " << field;
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find(field), std::string::npos) << e.what();
  }
}

TEST(LossDepthOrder, BadInputIsRefusedByName) {
  const Scene s = random_scene(2, false);
  Scene nan_point = s;
  nan_point.points[7] = std::nanf("");
  expect_refused(s.camera, nan_point.input(), {}, "points[2]");
  Scene ragged = s;
  ragged.points.pop_back();
  expect_refused(s.camera, ragged.input(), {}, "points has");
  Scene short_mask = s;
  short_mask.mask.pop_back();
  expect_refused(s.camera, short_mask.input(), {}, "mask has");
  Scene grey_mask = s;
  grey_mask.mask[5] = 255;
  expect_refused(s.camera, grey_mask.input(), {}, "mask[5]");
  Scene nan_depth = s;
  nan_depth.depth[9] = std::nanf("");
  expect_refused(s.camera, nan_depth.input(), {}, "object_depth[9]");
  Scene short_depth = s;
  short_depth.depth.resize(3);
  expect_refused(s.camera, short_depth.input(), {}, "object_depth has");
  expect_refused(s.camera, s.input(), {-1.0, 0.0, 2}, "weight");
  expect_refused(s.camera, s.input(), {1.0, std::nan(""), 2}, "margin");
  expect_refused(s.camera, s.input(), {1.0, 0.0, 0}, "cell");
  expect_refused(s.camera, s.input(), {1.0, 0.0, 2, 0.0}, "keep");
  expect_refused(s.camera, s.input(), {1.0, 0.0, 2, 1.5}, "keep");
  raster::Camera flat = s.camera;
  flat.fx = 0;
  expect_refused(flat, s.input(), {}, "camera");
}

}  // namespace
}  // namespace handsplat::ops
