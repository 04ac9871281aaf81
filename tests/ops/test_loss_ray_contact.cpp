// Contact along the camera's axis (host/ops/loss/ray_contact_loss.cpp) on a box whose faces give the
// answer in closed form: a hand in front moves on to the front face, one behind back to the back face,
// one beside the box to the middle of its depth (and one beside a cylinder to its axis); one a little
// inside pushed back out, one deeper inside let go; farther than the reach, or no contact within the
// span, nothing. The gradient
// against central finite differences of a shift along the axis (what Γ does there), under a rotated,
// scaled object pose and an oblique axis too, and its direction along the axis alone; bad input refused
// by name.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <random>

#include "handsplat/models/object_shapes.hpp"
#include "handsplat/ops/loss/ray_contact_loss.hpp"
#include "support/error_of.hpp"

namespace handsplat::ops {
namespace {

using Vec3 = Eigen::Vector3d;

// A box of full extents 10 x 8 x 6 cm, sharp enough (1 mm edge radius) that its faces are planes.
const SdfGrid& box_grid() {
  static const SdfGrid g = [] {
    const auto m = models::make_rounded_box(Vec3(0.10, 0.08, 0.06), 0.001, 8);
    return SdfGrid(m.vertices, m.faces, {96, 2});
  }();
  return g;
}

// The box centred at `centre` (identity rotation, scale 1) and a hand: a ball of points of radius 1 cm
// about `hand` (the 6 axis points and 8 diagonal ones), so its extent along each axis is exact.
PenetrationInput box_and_hand(const Vec3& centre, const Vec3& hand) {
  PenetrationInput in;
  in.translation = centre;
  std::vector<Vec3> pts;
  for (int a = 0; a < 3; ++a)
    for (double s : {-1.0, 1.0}) pts.push_back(hand + 0.01 * s * Vec3::Unit(a));
  for (int k = 0; k < 8; ++k)
    pts.push_back(hand + 0.01 / std::sqrt(3.0) * Vec3(k & 1 ? 1 : -1, k & 2 ? 1 : -1, k & 4 ? 1 : -1));
  for (const auto& p : pts)
    for (int a = 0; a < 3; ++a) in.points.push_back(static_cast<float>(p[a]));
  return in;
}

// The loss after shifting every point by e along the result's ray.
double shifted_value(const SdfGrid& g, PenetrationInput in, const Vec3& axis, const RayContactOptions& o, const Vec3& u,
                     double e) {
  for (size_t i = 0; i < in.points.size(); ++i) in.points[i] += static_cast<float>(e * u[static_cast<int>(i % 3)]);
  return ray_contact_loss(g, in, axis, o).value;
}

void expect_gradient_along_the_ray(const SdfGrid& g, const PenetrationInput& in, const Vec3& axis,
                                   const RayContactOptions& o, double e = 1.0 / 128) {
  const auto r = ray_contact_loss(g, in, axis, o);
  ASSERT_TRUE(r.active);
  // L is quadratic in a shift along the ray (t* moves with it one for one), so a central difference
  // is exact at any step e that keeps the same face and case; the float points' rounding (3e-8 m
  // each way) is its error, relative 3e-8 / e.
  const double fd = (shifted_value(g, in, axis, o, r.ray, e) - shifted_value(g, in, axis, o, r.ray, -e)) / (2 * e);
  EXPECT_NEAR(r.transl.dot(r.ray), fd, 1e-7 / e * std::abs(fd) + 1e-9);
  EXPECT_NEAR((r.transl - r.transl.dot(r.ray) * r.ray).norm(), 0.0, 1e-15);  // nothing across the ray
  EXPECT_NEAR(r.value, o.weight * r.shift * r.shift, 1e-15);
}

const Vec3 kAxis = Vec3::UnitZ();
const Vec3 kBox(0, 0, 0.5);  // front face at z 0.47, back face at 0.53

TEST(LossRayContact, HandInFrontMovesOnToTheFrontFace) {
  const auto in = box_and_hand(kBox, Vec3(0, 0, 0.42));  // deepest point 0.43: 4 cm short
  const RayContactOptions o{5.0, 0.08};
  const auto r = ray_contact_loss(box_grid(), in, kAxis, o);
  ASSERT_TRUE(r.active);
  EXPECT_TRUE(r.touches);
  EXPECT_NEAR(r.shift, 0.04, 2e-4);
  EXPECT_EQ(r.ray, kAxis);
  EXPECT_LT(r.transl.z(), 0);  // the descent direction, −∂L/∂Γ, is away from the camera
  expect_gradient_along_the_ray(box_grid(), in, kAxis, o);
}

TEST(LossRayContact, HandBehindMovesBackToTheBackFace) {
  const auto in = box_and_hand(kBox, Vec3(0, 0, 0.575));  // nearest point 0.565: 3.5 cm behind
  const RayContactOptions o{2.0, 0.08};
  const auto r = ray_contact_loss(box_grid(), in, kAxis, o);
  ASSERT_TRUE(r.touches);
  EXPECT_NEAR(r.shift, -0.035, 2e-4);
  expect_gradient_along_the_ray(box_grid(), in, kAxis, o);
}

TEST(LossRayContact, HandInsideIsPushedOutWithinTheHoldAndLetGoDeeper) {
  // Its deepest point 3 mm into the front face, within the 5 mm hold: back out by those 3 mm.
  const RayContactOptions o{1.0, 0.08};
  const auto shallow = ray_contact_loss(box_grid(), box_and_hand(kBox, Vec3(0, 0, 0.463)), kAxis, o);
  ASSERT_TRUE(shallow.active);
  EXPECT_TRUE(shallow.touches);
  EXPECT_NEAR(shallow.gap, -0.003, 2e-4);
  EXPECT_NEAR(shallow.shift, -0.003, 2e-4);
  expect_gradient_along_the_ray(box_grid(), box_and_hand(kBox, Vec3(0, 0, 0.463)), kAxis, o, 1.0 / 1024);
  // 1 mm short of it: pulled on by that millimetre, so contact is a rest from both sides.
  const auto short_of = ray_contact_loss(box_grid(), box_and_hand(kBox, Vec3(0, 0, 0.459)), kAxis, o);
  ASSERT_TRUE(short_of.active);
  EXPECT_NEAR(short_of.shift, 0.001, 2e-4);
  // Inside by 2 cm (nearest point 0.475, past the front face), beyond the hold: let go.
  const auto deep = ray_contact_loss(box_grid(), box_and_hand(kBox, Vec3(0, 0, 0.485)), kAxis, o);
  EXPECT_FALSE(deep.active);
  EXPECT_LT(deep.gap, -o.hold);
  EXPECT_EQ(deep.value, 0.0);
  EXPECT_EQ(deep.transl, Vec3::Zero());
  // With no hold, any contact lets go.
  RayContactOptions none = o;
  none.hold = 0;
  EXPECT_FALSE(ray_contact_loss(box_grid(), box_and_hand(kBox, Vec3(0, 0, 0.463)), kAxis, none).active);
}

TEST(LossRayContact, HandBesideTheBoxGoesToTheMiddleOfItsDepth) {
  // Beside the +x face, 3 cm off it (x 0.09, radius 1 cm), the axis parallel to the face: f is 3 cm
  // over the box's whole depth, and the hand belongs in the middle of it.
  const auto in = box_and_hand(kBox, Vec3(0.09, 0, 0.58));
  const RayContactOptions o{1.0, 0.08};
  const auto r = ray_contact_loss(box_grid(), in, kAxis, o);
  ASSERT_TRUE(r.active);
  EXPECT_FALSE(r.touches);
  EXPECT_NEAR(r.closest, 0.03, 2e-4);
  EXPECT_NEAR(r.shift, 0.5 - 0.58, 1e-3);
  expect_gradient_along_the_ray(box_grid(), in, kAxis, o);
  // The same hand farther than the reach from the face: nothing.
  const auto far = ray_contact_loss(box_grid(), in, kAxis, {1.0, 0.029});
  EXPECT_FALSE(far.active);
  EXPECT_EQ(far.value, 0.0);
  EXPECT_EQ(far.transl, Vec3::Zero());
}

TEST(LossRayContact, HandBesideACylinderGoesToItsAxisDepth) {
  // A cylinder along y: beside it, f is lowest where the ray passes its axis, a single point.
  const auto m = models::make_cylinder(0.035, 0.2, 0.002, 48, 4);
  const SdfGrid g(m.vertices, m.faces, {96, 2});
  const auto in = box_and_hand(Vec3(0, 0, 0.5), Vec3(0.06, 0.0, 0.45));
  const auto r = ray_contact_loss(g, in, kAxis, {1.0, 0.08});
  ASSERT_TRUE(r.active);
  EXPECT_FALSE(r.touches);
  EXPECT_NEAR(r.closest, 0.06 - 0.035 - 0.01, 5e-4);
  EXPECT_NEAR(r.shift, 0.05, 3e-3);  // the plateau's 2 mm spans a few millimetres of t about the axis
}

TEST(LossRayContact, GradientUnderARotatedScaledObject) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1, 1);
  int checked = 0;
  for (int k = 0; k < 8; ++k) {
    auto in = box_and_hand(Vec3(0.02 * u(rng), 0.02 * u(rng), 0.5), Vec3(0.03 * u(rng), 0.03 * u(rng), 0.40));
    in.rotation = Eigen::AngleAxisd(0.6 * u(rng), Vec3(u(rng), u(rng), u(rng)).normalized()).toRotationMatrix();
    in.scale = 1.0 + 0.2 * u(rng);
    const RayContactOptions o{3.0, 0.08};
    const Vec3 axis = Vec3(0.2 * u(rng), 0.2 * u(rng), 1.0).normalized();
    const auto r = ray_contact_loss(box_grid(), in, axis, o);
    if (!r.active) continue;
    SCOPED_TRACE(k);
    expect_gradient_along_the_ray(box_grid(), in, axis, o);
    ++checked;
  }
  EXPECT_GE(checked, 6);
}

TEST(LossRayContact, NoContactWithinTheSpanHasNoTarget) {
  // 4 cm short of the front face with a search of 3 cm each way: no root, and the closest approach
  // (f at the search's end, 1 cm) is not beside the object but in front of it, so reach decides.
  const auto in = box_and_hand(kBox, Vec3(0, 0, 0.42));
  const auto r = ray_contact_loss(box_grid(), in, kAxis, {1.0, 0.005, 0.03, 0.002});
  EXPECT_FALSE(r.active);
  EXPECT_NEAR(r.closest, 0.01, 2e-4);
  EXPECT_EQ(r.value, 0.0);
}

TEST(LossRayContact, BadInputIsRefusedByName) {
  const auto in = box_and_hand(kBox, Vec3(0, 0, 0.42));
  const auto& g = box_grid();
  auto err = [&](const PenetrationInput& p, const Vec3& cam, const RayContactOptions& o) {
    return test::error_of([&] { ray_contact_loss(g, p, cam, o); });
  };
  auto bad = in;
  bad.points[4] = std::nanf("");
  EXPECT_NE(err(bad, kAxis, {}).find("points[1] = ("), std::string::npos);
  bad = in;
  bad.points.pop_back();
  EXPECT_NE(err(bad, kAxis, {}).find("expected n*3"), std::string::npos);
  bad.points.clear();
  EXPECT_NE(err(bad, kAxis, {}).find("points has 0 floats"), std::string::npos);
  bad = in;
  bad.scale = -1;
  EXPECT_NE(err(bad, kAxis, {}).find("scale is -1"), std::string::npos);
  bad = in;
  bad.rotation(0, 0) = INFINITY;
  EXPECT_NE(err(bad, kAxis, {}).find("rotation or translation"), std::string::npos);
  EXPECT_NE(err(in, Vec3(0, NAN, 1), {}).find("direction (0, nan, 1) is not a unit vector"), std::string::npos);
  EXPECT_NE(err(in, Vec3(0, 0, 2), {}).find("is not a unit vector"), std::string::npos);
  EXPECT_NE(err(in, kAxis, {-1.0}).find("weight is -1"), std::string::npos);
  EXPECT_NE(err(in, kAxis, {1.0, 0.0}).find("reach is 0"), std::string::npos);
  EXPECT_NE(err(in, kAxis, {1.0, 0.08, -0.1}).find("span is -0.1"), std::string::npos);
  EXPECT_NE(err(in, kAxis, {1.0, 0.08, 0.15, 0.0}).find("step is 0"), std::string::npos);
  EXPECT_NE(err(in, kAxis, {1.0, 0.08, 0.15, 0.002, NAN}).find("plateau is nan"), std::string::npos);
  EXPECT_NE(err(in, kAxis, {1.0, 0.08, 10.0, 0.002}).find("expected at most 1000"), std::string::npos);
  EXPECT_NE(err(in, kAxis, {1.0, 0.08, 0.15, 0.002, 0.002, -1.0}).find("hold is -1"), std::string::npos);
  EXPECT_NE(test::error_of([&] { ray_contact_loss(SdfGrid(), in, kAxis); }).find("grid is empty"), std::string::npos);
}

}  // namespace
}  // namespace handsplat::ops
