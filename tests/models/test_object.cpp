// Objects (host/models/object_model.cpp, object_shapes.cpp) and the surface distance of the motion
// script: built-in shapes are closed, outward and of the documented size; the coarse mesh is coarser
// but close; posing matches R s X + t; errors name the file.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <numbers>

#include "handsplat/models/object_model.hpp"
#include "handsplat/models/object_shapes.hpp"
#include "handsplat/models/synth/motion_script.hpp"
#include "support/temp_dir.hpp"

namespace models = handsplat::models;
namespace io = handsplat::io;

namespace {

double volume(const io::TriMesh& m) {
  double v = 0;
  for (int f = 0; f < m.num_faces(); ++f) {
    const Eigen::Vector3d a = m.vertices.row(m.faces(f, 0)), b = m.vertices.row(m.faces(f, 1)),
                          c = m.vertices.row(m.faces(f, 2));
    v += a.dot(b.cross(c)) / 6;
  }
  return v;
}

// Closed and consistently oriented: every directed edge appears once and its reverse once.
bool closed_and_oriented(const io::TriMesh& m) {
  std::map<std::pair<int, int>, int> directed;
  for (int f = 0; f < m.num_faces(); ++f)
    for (int k = 0; k < 3; ++k) ++directed[{m.faces(f, k), m.faces(f, (k + 1) % 3)}];
  for (const auto& [e, n] : directed) {
    if (n != 1) return false;
    auto it = directed.find({e.second, e.first});
    if (it == directed.end() || it->second != 1) return false;
  }
  return true;
}

}  // namespace

TEST(Object, BuiltinShapesAreClosedOutwardAndSized) {
  const auto names = models::builtin_object_names();
  ASSERT_GE(names.size(), 3u);
  for (const auto& name : names) {
    const io::TriMesh m = models::make_builtin_object(name);
    SCOPED_TRACE(name);
    EXPECT_NO_THROW(io::validate_mesh(m, name));
    EXPECT_TRUE(closed_and_oriented(m));
    EXPECT_GT(volume(m), 0);  // outward faces
    ASSERT_TRUE(m.has_colors());
    const Eigen::Vector3d ext = m.vertices.colwise().maxCoeff() - m.vertices.colwise().minCoeff();
    EXPECT_GT(ext.maxCoeff(), 0.08);  // hand-held, bimanual
    EXPECT_LT(ext.maxCoeff(), 0.25);
    EXPECT_GT(m.num_vertices(), 500);
  }
  // Rounded box of 0.16 x 0.10 x 0.09 with 8 mm edges: volume = box - edge and corner losses,
  // V = abc - (4 - π) r² (a + b + c - 6r) - (8 - 4π/3) r³ (exact for a rounded box).
  const double a = 0.16, b = 0.10, c = 0.09, r = 0.008;
  const double want =
      a * b * c - (4 - std::numbers::pi) * r * r * (a + b + c - 6 * r) - (8 - 4 * std::numbers::pi / 3) * r * r * r;
  const io::TriMesh box = models::make_builtin_object("box");
  EXPECT_NEAR(volume(box), want, 0.01 * want);  // tessellation of the rounded edges
  const Eigen::Vector3d ext = box.vertices.colwise().maxCoeff() - box.vertices.colwise().minCoeff();
  EXPECT_NEAR(ext.x(), a, 1e-9);
  EXPECT_NEAR(ext.z(), c, 1e-9);
  // Cylinder r = 4 cm, h = 19 cm (bevel 6 mm removes a little).
  const double vc = std::numbers::pi * 0.04 * 0.04 * 0.19;
  EXPECT_NEAR(volume(models::make_builtin_object("cylinder")), vc, 0.03 * vc);
}

TEST(Object, UnknownNameListsTheBuiltins) {
  try {
    models::make_builtin_object("teapot");
    FAIL() << "expected an error";
  } catch (const std::runtime_error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("unknown object 'teapot'"), std::string::npos) << msg;
    EXPECT_NE(msg.find("box, cylinder, bottle, blob"), std::string::npos) << msg;
  }
}

TEST(Object, CoarseMeshIsCoarserButClose) {
  for (const auto& name : models::builtin_object_names()) {
    SCOPED_TRACE(name);
    const io::TriMesh fine = models::make_builtin_object(name);
    const io::TriMesh coarse = models::coarsen_mesh(fine, 9, 3);
    EXPECT_NO_THROW(io::validate_mesh(coarse, "coarse"));
    EXPECT_LT(coarse.num_vertices(), fine.num_vertices() / 3);
    EXPECT_GT(coarse.num_vertices(), 30);
    EXPECT_NEAR(volume(coarse), volume(fine), 0.2 * volume(fine));
    // Every coarse vertex lies near the true surface, but not all on it (it is a different mesh).
    const models::synth::SurfaceDistance sdf(fine);
    double worst = 0, mean = 0;
    for (int i = 0; i < coarse.num_vertices(); ++i) {
      const double d = std::abs(sdf(coarse.vertices.row(i).transpose()));
      worst = std::max(worst, d);
      mean += d / coarse.num_vertices();
    }
    EXPECT_LT(worst, 0.012);
    EXPECT_GT(mean, 0.0003);
    ASSERT_TRUE(coarse.has_colors());
  }
  EXPECT_THROW(models::coarsen_mesh(models::make_builtin_object("box"), 1, 0), std::runtime_error);
}

TEST(Object, PosingIsRotationScaleTranslation) {
  io::TriMesh m = models::make_rounded_box({0.1, 0.1, 0.1}, 0.01, 4);
  const models::ObjectModel obj(m, 2.0);
  models::RigidPose pose;
  pose.rotation = Eigen::Vector3d(0, 0, std::numbers::pi / 2);  // x -> y, y -> -x
  pose.translation = Eigen::Vector3d(1, 2, 3);
  const io::Points3 p = obj.posed_vertices(pose);
  for (int i = 0; i < m.num_vertices(); ++i) {
    const Eigen::Vector3d v = m.vertices.row(i).transpose();
    const Eigen::Vector3d want(1 - 2 * v.y(), 2 + 2 * v.x(), 3 + 2 * v.z());
    ASSERT_LT((p.row(i).transpose() - want).norm(), 1e-12) << "vertex " << i;
  }
  const Eigen::Matrix4d M = models::rigid_matrix(pose, 2.0);
  const Eigen::Vector4d h = M * Eigen::Vector4d(m.vertices(5, 0), m.vertices(5, 1), m.vertices(5, 2), 1);
  EXPECT_LT((h.head<3>() - p.row(5).transpose()).norm(), 1e-12);
  // Normals rotate (unit, outward: +x face normal becomes +y).
  const io::Points3 n = obj.posed_normals(pose);
  EXPECT_NEAR(n.row(0).norm(), 1.0, 1e-12);
  const Eigen::Vector3d r(0.3, -1.1, 0.7);
  EXPECT_LT((models::rotation_to_axis_angle(models::rodrigues(r)) - r).norm(), 1e-9);
  EXPECT_THROW(models::ObjectModel(m, 0.0), std::runtime_error);
  EXPECT_THROW(models::ObjectModel(m, std::nan("")), std::runtime_error);
}

TEST(Object, LoadNamesTheFile) {
  const handsplat::test::TempDir tmp = handsplat::test::TempDir::for_current_test("object");
  const auto& dir = tmp.path();
  const auto good = dir / "box.ply";
  io::write_mesh(good, models::make_builtin_object("box"));
  const auto obj = models::ObjectModel::load(good, 1.5);
  EXPECT_DOUBLE_EQ(obj.scale(), 1.5);
  EXPECT_EQ(obj.num_vertices(), models::make_builtin_object("box").num_vertices());
  const auto bad = dir / "bad.obj";
  std::ofstream(bad) << "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n";
  try {
    models::ObjectModel::load(bad);
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(bad.string()), std::string::npos) << e.what();
  }
}

TEST(Object, SurfaceDistanceAndRayCast) {
  const io::TriMesh box = models::make_rounded_box({0.16, 0.10, 0.09}, 0.008, 24);
  const models::synth::SurfaceDistance sdf(box);
  // Face centre of +x is at x = 0.08.
  EXPECT_NEAR(sdf({0.085, 0.0, 0.0}), 0.005, 0.0015);
  EXPECT_NEAR(sdf({0.075, 0.0, 0.0}), -0.005, 0.0015);
  EXPECT_NEAR(sdf({0.0, 0.07, 0.0}), 0.02, 0.0015);
  EXPECT_DOUBLE_EQ(sdf({1.0, 0.0, 0.0}), 0.03);  // beyond the range
  Eigen::Vector3d p, n;
  ASSERT_TRUE(sdf.ray_cast(Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitX(), p, n));
  EXPECT_NEAR(p.x(), 0.08, 1e-9);
  EXPECT_NEAR(n.x(), 1.0, 1e-9);
  ASSERT_TRUE(sdf.ray_cast(Eigen::Vector3d::Zero(), -Eigen::Vector3d::UnitZ(), p, n));
  EXPECT_NEAR(p.z(), -0.045, 1e-9);
  EXPECT_FALSE(sdf.ray_cast(Eigen::Vector3d(1, 0, 0), Eigen::Vector3d::UnitX(), p, n));
}
