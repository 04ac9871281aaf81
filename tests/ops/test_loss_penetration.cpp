// The signed-distance grid (host/ops/loss/sdf_grid.cpp), the penetration term
// (host/ops/loss/penetration_loss.cpp) and the surface contact term (surface_contact_loss.cpp): node values against
// analytic box SDFs, signs of the cylinder, the bottle's coarse initial mesh and the bundled sample's mesh file (the
// volume the signs enclose against the mesh's own volume), sample()'s gradient and the loss's dL/dx against central
// finite differences, exactly zero outside, empty input, non-finite input refused by name; the contact term's value at
// the brute-force nearest point, its gradient against a finite-difference shift of the whole hand (what Γ does), and
// exactly zero at contact, inside and beyond its reach.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <random>

#include "handsplat/io/mesh_io.hpp"
#include "handsplat/models/object_shapes.hpp"
#include "handsplat/ops/loss/penetration_loss.hpp"
#include "handsplat/ops/loss/sdf_grid.hpp"
#include "handsplat/ops/loss/surface_contact_loss.hpp"
#include "support/finite_diff.hpp"
#include "support/source_dir.hpp"
#include "support/temp_dir.hpp"

namespace handsplat::ops {
namespace {

using Vec3 = Eigen::Vector3d;

SdfGrid grid_of(const io::TriMesh& m, int cells = 64) { return SdfGrid(m.vertices, m.faces, {cells, 2}); }

// Exact SDF of a box of half extents b with edges rounded by r (r = 0: sharp).
double rounded_box_sdf(const Vec3& p, const Vec3& b, double r) {
  const Vec3 q = p.cwiseAbs() - (b.array() - r).matrix();
  return q.cwiseMax(0.0).norm() + std::min(q.maxCoeff(), 0.0) - r;
}

double mesh_volume(const io::TriMesh& m) {
  double v = 0;
  for (int f = 0; f < m.num_faces(); ++f) {
    const Vec3 a = m.vertices.row(m.faces(f, 0)), b = m.vertices.row(m.faces(f, 1)), c = m.vertices.row(m.faces(f, 2));
    v += a.dot(b.cross(c)) / 6.0;
  }
  return std::abs(v);
}

// Volume enclosed by the signs: each node counts for its cell's share inside, clamp(1/2 − d/h, 0, 1)
// (exact for a plane through the grid), so a wrong sign anywhere away from the surface shows.
double inside_volume(const SdfGrid& g) {
  double n = 0;
  const auto& N = g.nodes();
  for (int k = 0; k < N[2]; ++k)
    for (int j = 0; j < N[1]; ++j)
      for (int i = 0; i < N[0]; ++i) n += std::clamp(0.5 - g.node(i, j, k) / g.spacing(), 0.0, 1.0);
  return n * std::pow(g.spacing(), 3);
}

// A uniform random point of the grid's box.
Vec3 grid_point(const SdfGrid& g, std::mt19937& rng) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  Vec3 p;
  for (int a = 0; a < 3; ++a) p[a] = g.origin()[a] + u(rng) * (g.nodes()[a] - 1) * g.spacing();
  return p;
}

// A point of the grid whose fractional cell coordinates are in [0.1, 0.9] on every axis, so a finite
// difference of step << 0.1 h stays inside one trilinear cell.
Vec3 cell_interior_point(const SdfGrid& g, std::mt19937& rng) {
  std::uniform_real_distribution<double> f(0.1, 0.9);
  Vec3 p;
  for (int a = 0; a < 3; ++a) {
    std::uniform_int_distribution<int> cell(0, g.nodes()[a] - 2);
    p[a] = g.origin()[a] + (cell(rng) + f(rng)) * g.spacing();
  }
  return p;
}

TEST(SdfGrid, PointTriangleDistanceByRegion) {
  const Vec3 a(0, 0, 0), b(1, 0, 0), c(0, 1, 0);
  EXPECT_DOUBLE_EQ(point_triangle_distance({0.2, 0.2, 1.0}, a, b, c), 1.0);         // face
  EXPECT_DOUBLE_EQ(point_triangle_distance({-1, -1, 0}, a, b, c), std::sqrt(2.0));  // vertex a
  EXPECT_DOUBLE_EQ(point_triangle_distance({0.5, -1, 0}, a, b, c), 1.0);            // edge ab
  EXPECT_NEAR(point_triangle_distance({1, 1, 0}, a, b, c), std::sqrt(0.5), 1e-15);  // edge bc
  EXPECT_DOUBLE_EQ(point_triangle_distance({2, 0, 0}, a, b, b), 1.0);               // degenerate face
}

// Node values are the exact distance to the mesh, which for a sharp box is the analytic SDF. Between
// nodes the interpolant is a convex combination of node values, and the SDF is 1-Lipschitz, so the
// error is at most Σ w_j |n_j − x| <= (√3/2) h (at a cell's centre); it is exact where one face is the
// nearest feature over the whole cell (the SDF is linear there).
TEST(SdfGrid, SharpBoxMatchesTheAnalyticSdf) {
  const Vec3 size(0.16, 0.10, 0.09);
  const auto mesh = models::make_rounded_box(size, 0.0, 24);
  const auto t0 = std::chrono::steady_clock::now();
  const SdfGrid g = grid_of(mesh);
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  std::printf("box (%d faces), 64 cells: %d x %d x %d nodes, h = %.3g mm, built in %.1f ms\n", mesh.num_faces(),
              g.nodes()[0], g.nodes()[1], g.nodes()[2], g.spacing() * 1e3, ms);
  EXPECT_EQ(g.nodes()[0], 65);
  EXPECT_NEAR(g.spacing(), 0.16 / 60, 1e-15);
  const auto& N = g.nodes();
  double worst = 0;
  for (int k = 0; k < N[2]; ++k)
    for (int j = 0; j < N[1]; ++j)
      for (int i = 0; i < N[0]; ++i)
        worst = std::max(worst, std::abs(g.node(i, j, k) - rounded_box_sdf(g.node_position(i, j, k), size / 2, 0)));
  EXPECT_LT(worst, 1e-12) << "worst node error";
  std::mt19937 rng(3);
  const double tol = std::sqrt(3.0) / 2 * g.spacing() + 1e-12;
  double worst_between = 0;
  for (int n = 0; n < 20000; ++n) {
    const Vec3 p = grid_point(g, rng);
    const double err = std::abs(g.sample(p).distance - rounded_box_sdf(p, size / 2, 0));
    worst_between = std::max(worst_between, err);
    ASSERT_LE(err, tol) << "at (" << p.transpose() << ")";
  }
  std::printf("worst error between nodes %.3g mm (bound %.3g mm)\n", worst_between * 1e3, tol * 1e3);
  // Beyond the grid the sample is |x − c| + d(c) (c the nearest point of the grid's box): positive,
  // and at least the true distance less the interpolation error at c (1-Lipschitz).
  std::uniform_real_distribution<double> far(-0.5, 0.5);
  for (int n = 0; n < 2000; ++n) {
    const Vec3 p(far(rng), far(rng), far(rng));
    const double got = g.sample(p).distance, want = rounded_box_sdf(p, size / 2, 0);
    if (want > 0.1) {
      ASSERT_GT(got, 0) << "at (" << p.transpose() << ")";
      ASSERT_GE(got, want - tol) << "at (" << p.transpose() << ")";
    }
  }
}

// The built-in box is rounded and tessellated: its mesh lies within H of the analytic rounded box
// (H measured at face centroids and edge midpoints, where a chord sags most), and the unsigned
// distances of two surfaces H apart differ by at most H (2H where the signs differ, between them).
TEST(SdfGrid, BuiltInBoxMatchesTheAnalyticRoundedBox) {
  const Vec3 half(0.08, 0.05, 0.045);
  const double r = 0.008;
  const auto mesh = models::make_builtin_object("box");
  double sag = 0;
  for (int f = 0; f < mesh.num_faces(); ++f) {
    const Vec3 a = mesh.vertices.row(mesh.faces(f, 0)), b = mesh.vertices.row(mesh.faces(f, 1)),
               c = mesh.vertices.row(mesh.faces(f, 2));
    for (const Vec3& p : {Vec3((a + b + c) / 3), Vec3((a + b) / 2), Vec3((b + c) / 2), Vec3((c + a) / 2)})
      sag = std::max(sag, std::abs(rounded_box_sdf(p, half, r)));
  }
  const SdfGrid g = grid_of(mesh);
  std::printf("built-in box: sag %.3g mm, h %.3g mm\n", sag * 1e3, g.spacing() * 1e3);
  const double node_tol = 2 * sag + 1e-12;
  const auto& N = g.nodes();
  for (int k = 0; k < N[2]; ++k)
    for (int j = 0; j < N[1]; ++j)
      for (int i = 0; i < N[0]; ++i) {
        const Vec3 p = g.node_position(i, j, k);
        ASSERT_NEAR(g.node(i, j, k), rounded_box_sdf(p, half, r), node_tol) << "node " << i << " " << j << " " << k;
      }
  std::mt19937 rng(4);
  const double tol = std::sqrt(3.0) / 2 * g.spacing() + node_tol;
  for (int n = 0; n < 20000; ++n) {
    const Vec3 p = grid_point(g, rng);
    ASSERT_NEAR(g.sample(p).distance, rounded_box_sdf(p, half, r), tol) << "at (" << p.transpose() << ")";
  }
}

TEST(SdfGrid, CylinderSignsAndDepths) {
  const double radius = 0.04, half_height = 0.095;
  const auto mesh = models::make_builtin_object("cylinder");
  const SdfGrid g = grid_of(mesh);
  // A 48-gon's inscribed radius is r cos(π/48): the flat sides are 0.09 mm inside the circle.
  const double tol = radius * (1 - std::cos(std::numbers::pi / 48)) + std::sqrt(3.0) / 2 * g.spacing();
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> angle(0, 2 * std::numbers::pi), y(-0.07, 0.07);
  for (int n = 0; n < 2000; ++n) {
    const double a = angle(rng), yy = y(rng);
    for (double rho : {0.0, 0.3, 0.7, 0.9, 1.05, 1.1}) {  // inside the grid (2 cells of margin)
      const Vec3 p(rho * radius * std::cos(a), yy, rho * radius * std::sin(a));
      const double want = rho < 1 ? -std::min(radius * (1 - rho), half_height - std::abs(yy)) : radius * (rho - 1);
      const double got = g.sample(p).distance;
      ASSERT_EQ(got < 0, rho < 1) << "rho " << rho << " at (" << p.transpose() << ") got " << got;
      ASSERT_NEAR(got, want, tol) << "rho " << rho << " at (" << p.transpose() << ")";
    }
  }
  EXPECT_GT(g.sample({0, 0.2, 0}).distance, 0.1);    // above the top, beyond the grid
  EXPECT_GT(g.sample({0.1, 0, 0}).distance, 0.055);  // beside it, beyond the grid
  EXPECT_GT(g.sample({0, 5.0, 0}).distance, 4.8);
  EXPECT_NEAR(inside_volume(g) / mesh_volume(mesh), 1.0, 0.05);
}

// Meshes as the joint stage gets them: read from a file (the bundled sample's initial estimate, and the
// synthetic generator's coarse bottle written out and read back). Vertex clustering makes these
// irregular, so their signs are checked through the volume they enclose and at points deep inside and
// well outside.
TEST(SdfGrid, MeshesReadFromFilesHaveConsistentSigns) {
  test::TempDir dir("sdf");
  const auto bottle = models::coarsen_mesh(models::make_builtin_object("bottle"), 9, 3);
  io::write_obj(dir.path() / "bottle.obj", bottle);
  for (const auto& file :
       {test::source_dir() / "data" / "sample" / "meshes" / "object_initial.ply", dir.path() / "bottle.obj"}) {
    const io::TriMesh mesh = io::read_mesh(file);
    const auto t0 = std::chrono::steady_clock::now();
    const SdfGrid g = grid_of(mesh);
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    const double vol = inside_volume(g), want = mesh_volume(mesh);
    std::printf("%s: %d faces, built in %.1f ms, inside volume %.4g vs mesh %.4g cm^3\n", file.filename().c_str(),
                mesh.num_faces(), ms, vol * 1e6, want * 1e6);
    EXPECT_NEAR(vol / want, 1.0, 0.05) << file;
    // The negative nodes are those whose nearest face is seen from behind (the mesh is oriented
    // outward): the sign agrees with the nearest face's normal wherever that is unambiguous.
    const auto& N = g.nodes();
    int checked = 0, disagree = 0;
    for (int k = 0; k < N[2]; ++k)
      for (int j = 0; j < N[1]; ++j)
        for (int i = 0; i < N[0]; ++i) {
          if ((i + j + k) % 7 != 0) continue;  // a sample of the nodes keeps the brute force cheap
          const Vec3 p = g.node_position(i, j, k);
          double best = 1e30;
          int face = -1;
          Vec3 closest = Vec3::Zero();
          for (int f = 0; f < mesh.num_faces(); ++f) {
            Vec3 q;
            const double d =
                point_triangle_distance(p, mesh.vertices.row(mesh.faces(f, 0)), mesh.vertices.row(mesh.faces(f, 1)),
                                        mesh.vertices.row(mesh.faces(f, 2)), &q);
            if (d < best) best = d, face = f, closest = q;
          }
          ASSERT_NEAR(std::abs(g.node(i, j, k)), best, 1e-12) << file << " node " << i << " " << j << " " << k;
          const Vec3 a = mesh.vertices.row(mesh.faces(face, 0)), b = mesh.vertices.row(mesh.faces(face, 1)),
                     c = mesh.vertices.row(mesh.faces(face, 2));
          const Vec3 normal = (b - a).cross(c - a).normalized();
          const Vec3 offset = p - closest;
          // Only where the closest point is inside the face (not on an edge or vertex, where the face
          // normal alone does not decide) and the node is not on the surface.
          if (best < 0.5 * g.spacing() || std::abs(offset.normalized().dot(normal)) < 0.999) continue;
          ++checked;
          disagree += (g.node(i, j, k) < 0) != (offset.dot(normal) < 0);
        }
    EXPECT_GT(checked, 100) << file;
    EXPECT_EQ(disagree, 0) << file << ": of " << checked << " nodes";
  }
}

TEST(SdfGrid, BuildsEveryBuiltInObjectQuickly) {
  for (const auto& name : models::builtin_object_names()) {
    const auto mesh = models::make_builtin_object(name);
    const auto t0 = std::chrono::steady_clock::now();
    const SdfGrid g = grid_of(mesh);
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    std::printf("%s: %d faces, %d x %d x %d nodes, %.1f ms\n", name.c_str(), mesh.num_faces(), g.nodes()[0],
                g.nodes()[1], g.nodes()[2], ms);
    EXPECT_LT(g.sample(Vec3::Zero()).distance, 0) << name << ": the origin is inside every built-in shape";
    EXPECT_NEAR(inside_volume(g) / mesh_volume(mesh), 1.0, 0.05) << name;
  }
}

TEST(SdfGrid, SampleGradientMatchesFiniteDifferences) {
  const SdfGrid g = grid_of(models::make_builtin_object("blob"), 24);
  std::mt19937 rng(6);
  const double step = 1e-6 * g.spacing();
  for (int n = 0; n < 300; ++n) {
    const Vec3 p = cell_interior_point(g, rng);
    const SdfSample s = g.sample(p);
    Vec3 x = p;
    for (int a = 0; a < 3; ++a) {
      const double fd = test::central_difference([&] { return g.sample(x).distance; }, x[a], step);
      ASSERT_NEAR(s.gradient[a], fd, 1e-6) << "axis " << a << " at (" << p.transpose() << ")";
    }
  }
  // Outside the grid: distance to the box plus the clamped sample.
  const Vec3 far_lo = g.origin() - Vec3(0.03, 0.01, 0.02);
  for (const Vec3& p : {far_lo, Vec3(0.5, 0.001, 0.0013), Vec3(0.0012, -0.3, 0.0017)}) {
    const SdfSample s = g.sample(p);
    EXPECT_GT(s.distance, 0);
    Vec3 x = p;
    for (int a = 0; a < 3; ++a)
      EXPECT_NEAR(s.gradient[a], test::central_difference([&] { return g.sample(x).distance; }, x[a], step), 1e-6)
          << "axis " << a << " at (" << p.transpose() << ")";
  }
  EXPECT_DOUBLE_EQ(g.sample({5, 0, 0}).gradient[0], 1.0);  // beyond the +x face it grows with x
}

struct PosedCase {
  SdfGrid grid;
  PenetrationInput input;
};

// The blob posed with a rotation, a translation and a scale, and points around and inside it. Points
// are float (as the joint stage passes them) on a 2^-14 m lattice so that ±2^-16 steps are exact.
PosedCase posed_case(int n, unsigned seed) {
  PosedCase c{grid_of(models::make_builtin_object("blob"), 32), {}};
  c.input.rotation = Eigen::AngleAxisd(0.7, Vec3(1, 2, -0.5).normalized()).toRotationMatrix();
  c.input.translation = Vec3(0.05, -0.02, 0.4);
  c.input.scale = 1.3;
  std::mt19937 rng(seed);
  std::normal_distribution<double> u(0.0, 0.05);
  for (int i = 0; i < n; ++i) {
    const Vec3 y(u(rng), u(rng), u(rng));
    const Vec3 x = c.input.scale * c.input.rotation * y + c.input.translation;
    for (int a = 0; a < 3; ++a) c.input.points.push_back(static_cast<float>(std::round(x[a] * 16384) / 16384));
  }
  return c;
}

TEST(LossPenetration, ValueIsTheScaledCanonicalDepth) {
  auto c = posed_case(400, 7);
  const auto r = penetration_loss(c.grid, c.input, {2.5});
  double want = 0;
  int inside = 0;
  for (size_t i = 0; i * 3 < c.input.points.size(); ++i) {
    const Vec3 x(c.input.points[i * 3], c.input.points[i * 3 + 1], c.input.points[i * 3 + 2]);
    const double d = c.grid.sample(c.input.rotation.transpose() * (x - c.input.translation) / c.input.scale).distance;
    if (d < 0) want += 2.5 * std::pow(c.input.scale * d, 2), ++inside;
  }
  EXPECT_GT(inside, 50);
  EXPECT_EQ(r.inside, inside);
  EXPECT_NEAR(r.value, want, 1e-12 * want);
  EXPECT_GT(r.max_depth, 0.01);
}

TEST(LossPenetration, GradientMatchesFiniteDifferences) {
  auto c = posed_case(300, 8);
  const auto r = penetration_loss(c.grid, c.input, {3.0});
  const float step = 1.0f / 65536;  // exact in float at these magnitudes
  int checked = 0;
  for (size_t i = 0; i * 3 < c.input.points.size(); ++i) {
    for (int a = 0; a < 3; ++a) {
      auto hi = c.input, lo = c.input;
      hi.points[i * 3 + a] += step;
      lo.points[i * 3 + a] -= step;
      // Skip the few steps that cross a cell face or the surface (the interpolant's kinks).
      auto cell_of = [&](const PenetrationInput& in) {
        const Vec3 x(in.points[i * 3], in.points[i * 3 + 1], in.points[i * 3 + 2]);
        const Vec3 u = (in.rotation.transpose() * (x - in.translation) / in.scale - c.grid.origin()) / c.grid.spacing();
        return Eigen::Vector3i(std::floor(u[0]), std::floor(u[1]), std::floor(u[2]));
      };
      if (cell_of(hi) != cell_of(lo)) continue;
      PenetrationInput one = c.input;
      one.points.assign(c.input.points.begin() + i * 3, c.input.points.begin() + i * 3 + 3);
      auto one_hi = one, one_lo = one;
      one_hi.points[a] += step, one_lo.points[a] -= step;
      const double f0 = penetration_loss(c.grid, one, {3.0}).value;
      const double fp = penetration_loss(c.grid, one_hi, {3.0}).value,
                   fm = penetration_loss(c.grid, one_lo, {3.0}).value;
      if ((f0 == 0) != (fp == 0) || (f0 == 0) != (fm == 0)) continue;
      const double fd = (fp - fm) / (2.0 * step);
      // Central differences of a polynomial of degree 6 in the step: error O((step / cell)²) relative.
      ASSERT_NEAR(r.points[i * 3 + a], fd, 1e-4 * std::abs(fd) + 1e-10) << "point " << i << " axis " << a;
      checked += f0 > 0;
    }
  }
  EXPECT_GT(checked, 100);
}

TEST(LossPenetration, PointsOutsideGiveExactlyZero) {
  auto c = posed_case(0, 9);
  std::mt19937 rng(9);
  std::uniform_real_distribution<double> angle(-1, 1);
  for (int i = 0; i < 500; ++i) {
    const Vec3 dir = Vec3(angle(rng), angle(rng), angle(rng)).normalized();
    // 0.12 m in canonical units is outside the blob (radius 0.055, stretched by at most 1.3, bumps small).
    const Vec3 x = c.input.scale * c.input.rotation * (0.12 * dir) + c.input.translation;
    for (int a = 0; a < 3; ++a) c.input.points.push_back(static_cast<float>(x[a]));
  }
  for (float far : {10.0f, -40.0f}) c.input.points.insert(c.input.points.end(), {far, far, far});
  const auto r = penetration_loss(c.grid, c.input, {1e5});
  EXPECT_EQ(r.value, 0.0);
  EXPECT_EQ(r.inside, 0);
  EXPECT_EQ(r.max_depth, 0.0);
  ASSERT_EQ(r.points.size(), c.input.points.size());
  for (double g : r.points) ASSERT_EQ(g, 0.0);
}

TEST(LossPenetration, EmptyPointSetGivesZero) {
  auto c = posed_case(0, 10);
  const auto r = penetration_loss(c.grid, c.input);
  EXPECT_EQ(r.value, 0.0);
  EXPECT_TRUE(r.points.empty());
  EXPECT_EQ(r.inside, 0);
}

TEST(LossPenetration, NonFiniteInputIsRefusedByName) {
  auto c = posed_case(3, 11);
  auto expect_error = [&](const PenetrationInput& in, const std::string& want) {
    try {
      penetration_loss(c.grid, in);
      ADD_FAILURE() << "expected an error containing " << want;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(want), std::string::npos) << e.what();
    }
  };
  auto in = c.input;
  in.points[4] = std::numeric_limits<float>::quiet_NaN();
  expect_error(in, "points[1] = (");
  in = c.input;
  in.points[8] = std::numeric_limits<float>::infinity();
  expect_error(in, "points[2]");
  in = c.input;
  in.points.pop_back();
  expect_error(in, "points has 8 floats, expected n*3");
  in = c.input;
  in.translation[1] = std::nan("");
  expect_error(in, "rotation or translation is not finite");
  in = c.input;
  in.scale = 0;
  expect_error(in, "scale is 0");
  EXPECT_THROW(penetration_loss(SdfGrid(), c.input), std::invalid_argument);
  EXPECT_THROW(c.grid.sample({std::nan(""), 0, 0}), std::invalid_argument);
}

// A hand-sized cluster of points off the posed blob's +x side: canonical radius 0.09-0.12 m (the blob's
// extends to 0.055 x 1.3 at most, as PointsOutsideGiveExactlyZero uses), on posed_case's 2^-14 m lattice.
PosedCase hand_beside_blob(int n, unsigned seed) {
  PosedCase c = posed_case(0, seed);
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> spread(-0.3, 0.3), radius(0.09, 0.12);
  for (int i = 0; i < n; ++i) {
    const Vec3 y = radius(rng) * Vec3(1.0, spread(rng), spread(rng)).normalized();
    const Vec3 x = c.input.scale * c.input.rotation * y + c.input.translation;
    for (int a = 0; a < 3; ++a) c.input.points.push_back(static_cast<float>(std::round(x[a] * 16384) / 16384));
  }
  return c;
}

double world_distance(const PosedCase& c, const std::vector<float>& pts, size_t i) {
  const Vec3 x(pts[i * 3], pts[i * 3 + 1], pts[i * 3 + 2]);
  return c.input.scale *
         c.grid.sample(c.input.rotation.transpose() * (x - c.input.translation) / c.input.scale).distance;
}

TEST(LossSurfaceContact, ValueAndGradientAreTheNearestPointsAlone) {
  const auto c = hand_beside_blob(200, 12);
  const SurfaceContactOptions opt{4.0, 0.2};
  const auto r = surface_contact_loss(c.grid, c.input, opt);
  size_t best = 0;
  for (size_t i = 0; i * 3 < c.input.points.size(); ++i)
    if (world_distance(c, c.input.points, i) < world_distance(c, c.input.points, best)) best = i;
  const double d = world_distance(c, c.input.points, best);
  ASSERT_GT(d, 0.005);  // the case is what it claims: every point off the surface, within reach
  ASSERT_LT(d, opt.reach);
  EXPECT_EQ(r.nearest_index, static_cast<int>(best));
  EXPECT_NEAR(r.nearest, d, 1e-15);  // the same sample; only the scale's rounding differs
  EXPECT_NEAR(r.value, opt.weight * d * d, 1e-15);
  for (size_t i = 0; i * 3 < c.input.points.size(); ++i)
    for (int a = 0; a < 3; ++a)
      if (i != best) ASSERT_EQ(r.points[i * 3 + a], 0.0) << "point " << i;
}

TEST(LossSurfaceContact, GradientMatchesFiniteDifferencesOfAShiftedHand) {
  int checked = 0;
  for (unsigned seed = 20; seed < 30; ++seed) {
    const auto c = hand_beside_blob(60, seed);
    const SurfaceContactOptions opt{3.0, 0.2};
    const auto r = surface_contact_loss(c.grid, c.input, opt);
    Vec3 grad_shift = Vec3::Zero();  // dL/dΓ: every point moves with the hand
    for (size_t i = 0; i * 3 < r.points.size(); ++i)
      for (int a = 0; a < 3; ++a) grad_shift[a] += r.points[i * 3 + a];
    const float step = 1.0f / 65536;
    for (int a = 0; a < 3; ++a) {
      auto hi = c.input, lo = c.input;
      for (size_t i = 0; i * 3 < c.input.points.size(); ++i) hi.points[i * 3 + a] += step, lo.points[i * 3 + a] -= step;
      const auto rp = surface_contact_loss(c.grid, hi, opt), rm = surface_contact_loss(c.grid, lo, opt);
      if (rp.nearest_index != r.nearest_index || rm.nearest_index != r.nearest_index) continue;  // the minimum's kink
      const double fd = (rp.value - rm.value) / (2.0 * step);
      // Skip the steps whose nearest point crosses a cell face of the interpolant.
      if (std::abs(fd - grad_shift[a]) > 1e-4 * std::abs(fd) + 1e-9) {
        const Vec3 x(c.input.points[r.nearest_index * 3], c.input.points[r.nearest_index * 3 + 1],
                     c.input.points[r.nearest_index * 3 + 2]);
        const Vec3 u = (c.input.rotation.transpose() * (x - c.input.translation) / c.input.scale - c.grid.origin()) /
                       c.grid.spacing();
        const double frac = u[0] - std::floor(u[0]), fy = u[1] - std::floor(u[1]), fz = u[2] - std::floor(u[2]);
        ASSERT_TRUE(std::min({frac, 1 - frac, fy, 1 - fy, fz, 1 - fz}) < 1e-3)
            << "seed " << seed << " axis " << a << ": " << grad_shift[a] << " vs " << fd;
        continue;
      }
      checked += fd != 0;
    }
  }
  EXPECT_GT(checked, 20);
}

TEST(LossSurfaceContact, LetsGoAtContactInsideAndBeyondReach) {
  auto c = hand_beside_blob(50, 31);
  // Beyond reach: a reach just short of the nearest point's distance lets the whole hand go.
  const double nearest = surface_contact_loss(c.grid, c.input, {10.0, 1.0}).nearest;
  ASSERT_GT(nearest, 0.002);
  auto far = surface_contact_loss(c.grid, c.input, {10.0, 0.99 * nearest});
  EXPECT_EQ(far.value, 0.0);
  EXPECT_GT(surface_contact_loss(c.grid, c.input, {10.0, 1.01 * nearest}).value, 0.0);
  for (double g : far.points) ASSERT_EQ(g, 0.0);
  // One point inside the object: contact made, the penetration term's business.
  const Vec3 inside = c.input.scale * c.input.rotation * Vec3(0.02, 0, 0) + c.input.translation;
  for (int a = 0; a < 3; ++a) c.input.points.push_back(static_cast<float>(inside[a]));
  const auto in = surface_contact_loss(c.grid, c.input, {10.0, 0.2});
  EXPECT_LT(in.nearest, 0.0);
  EXPECT_EQ(in.value, 0.0);
  for (double g : in.points) ASSERT_EQ(g, 0.0);
  // No points: nothing to pull.
  const auto none = surface_contact_loss(c.grid, posed_case(0, 32).input);
  EXPECT_EQ(none.value, 0.0);
  EXPECT_EQ(none.nearest_index, -1);
  EXPECT_TRUE(std::isinf(none.nearest));
}

TEST(LossSurfaceContact, BadInputIsRefusedByName) {
  auto c = hand_beside_blob(3, 33);
  auto expect_error = [&](const PenetrationInput& in, const SurfaceContactOptions& opt, const std::string& want) {
    try {
      surface_contact_loss(c.grid, in, opt);
      ADD_FAILURE() << "expected an error containing " << want;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(want), std::string::npos) << e.what();
    }
  };
  auto in = c.input;
  in.points[4] = std::numeric_limits<float>::quiet_NaN();
  expect_error(in, {}, "points[1] = (");
  in = c.input;
  in.points.pop_back();
  expect_error(in, {}, "points has 8 floats, expected n*3");
  expect_error(c.input, {1.0, 0.0}, "reach is 0");
  expect_error(c.input, {-1.0, 0.03}, "weight is -1");
  in = c.input;
  in.scale = std::numeric_limits<double>::infinity();
  expect_error(in, {}, "scale is inf");
  EXPECT_THROW(surface_contact_loss(SdfGrid(), c.input), std::invalid_argument);
}

TEST(SdfGrid, BadMeshesAndOptionsAreRefused) {
  const auto box = models::make_builtin_object("box");
  EXPECT_THROW(SdfGrid(box.vertices, SdfFaces(0, 3)), std::invalid_argument);
  SdfFaces bad = box.faces;
  bad(3, 1) = box.num_vertices();
  EXPECT_THROW(SdfGrid(box.vertices, bad), std::invalid_argument);
  SdfVertices nan = box.vertices;
  nan(0, 0) = std::nan("");
  EXPECT_THROW(SdfGrid(nan, box.faces), std::invalid_argument);
  EXPECT_THROW(SdfGrid(box.vertices, box.faces, {4, 2}), std::invalid_argument);
  EXPECT_THROW(SdfGrid(box.vertices, box.faces, {64, 0}), std::invalid_argument);
}

}  // namespace
}  // namespace handsplat::ops
