// Forward checks of the double-precision rasterizer reference (project_gaussians.hpp, rasterize.hpp)
// against values worked out by hand from the render contract; gradients are in
// test_raster_reference_grad.cpp.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <functional>
#include <random>
#include <stdexcept>
#include <string>

#include "handsplat/ref/raster/rasterize.hpp"
#include "handsplat/ref/raster/spherical_harmonics.hpp"

namespace handsplat::ref {
namespace {

constexpr double kTol = 1e-12;

raster::Camera make_camera(int w, int h, double f) {
  raster::Camera c;
  c.width = w;
  c.height = h;
  c.fx = c.fy = f;
  c.cx = w / 2.0;
  c.cy = h / 2.0;
  return c;
}

// Appends one Gaussian; `color` has floats_per_gaussian entries.
void add(GaussiansD& g, Eigen::Vector3d mu, Eigen::Vector4d q, Eigen::Vector3d s, double o, std::vector<double> color) {
  for (int k = 0; k < 3; ++k) g.means.push_back(mu[k]);
  for (int k = 0; k < 4; ++k) g.quats.push_back(q[k]);
  for (int k = 0; k < 3; ++k) g.scales.push_back(s[k]);
  g.opacities.push_back(o);
  g.colors.insert(g.colors.end(), color.begin(), color.end());
}

void add_iso(GaussiansD& g, Eigen::Vector3d mu, double s, double o, std::vector<double> color) {
  add(g, mu, {1, 0, 0, 0}, {s, s, s}, o, std::move(color));
}

size_t px(const RenderRef& r, int i, int j) { return static_cast<size_t>(j) * r.width + i; }

const std::vector<double> kBg = {0.1, 0.2, 0.3};

// Camera 33x33, f = 50, centre 16.5: a Gaussian on the axis at z = 2 with σ = 0.02 has
// Σ₂ = (50·0.02/2)² + 0.3 = 0.55 on the diagonal.
TEST(RasterReference, IsotropicStraightAhead) {
  const raster::Camera cam = make_camera(33, 33, 50);
  GaussiansD g;
  add_iso(g, {0, 0, 2}, 0.02, 0.8, {0.9, 0.5, 0.1});
  const auto pr = project_reference(cam, g);
  ASSERT_EQ(pr.size(), 1u);
  const ProjectedRef& p = pr[0];
  EXPECT_TRUE(p.visible);
  EXPECT_NEAR(p.u, 16.5, kTol);
  EXPECT_NEAR(p.v, 16.5, kTol);
  EXPECT_NEAR(p.depth, 2.0, kTol);
  EXPECT_NEAR(p.cov2d[0], 0.55, kTol);
  EXPECT_NEAR(p.cov2d[1], 0.0, kTol);
  EXPECT_NEAR(p.cov2d[2], 0.55, kTol);
  EXPECT_NEAR(p.conic[0], 1 / 0.55, kTol);
  EXPECT_NEAR(p.conic[1], 0.0, kTol);
  EXPECT_NEAR(p.conic[2], 1 / 0.55, kTol);
  const double hw = std::sqrt(2 * std::log(255 * 0.8) * 0.55);  // 2.419
  EXPECT_NEAR(p.half_w, hw, kTol);
  EXPECT_NEAR(p.half_h, hw, kTol);
  // Centres 14.5 .. 18.5 lie within 16.5 ± 2.419.
  EXPECT_EQ(p.x_min, 14);
  EXPECT_EQ(p.x_max, 18);
  EXPECT_EQ(p.y_min, 14);
  EXPECT_EQ(p.y_max, 18);

  const RenderRef r = render_reference(cam, g, kBg);
  ASSERT_EQ(r.color.size(), 33u * 33u * 3u);
  const size_t c = px(r, 16, 16);
  EXPECT_NEAR(r.alpha[c], 0.8, kTol);
  EXPECT_NEAR(r.depth[c], 1.6, kTol);
  EXPECT_NEAR(r.final_t[c], 0.2, kTol);
  EXPECT_EQ(r.count[c], 1);
  for (int ch = 0; ch < 3; ++ch) EXPECT_NEAR(r.color[3 * c + ch], 0.8 * g.colors[ch] + 0.2 * kBg[ch], kTol);
  // One pixel right: d = (−1, 0).
  EXPECT_NEAR(r.alpha[px(r, 17, 16)], 0.8 * std::exp(-0.5 / 0.55), kTol);
  // d = (−2, −1): power = −5/(2·0.55), α = 0.0085 >= 1/255.
  EXPECT_NEAR(r.alpha[px(r, 18, 17)], 0.8 * std::exp(-2.5 / 0.55), kTol);
  // d = (−3, 0): α = 0.8·e^(−8.18) = 2.2e-4 < 1/255, not composited.
  EXPECT_EQ(r.count[px(r, 19, 16)], 0);
  EXPECT_EQ(r.alpha[px(r, 19, 16)], 0.0);
  EXPECT_NEAR(r.color[3 * px(r, 19, 16) + 2], kBg[2], kTol);
}

// Off axis: p = (0.2, −0.1, 2), J = [[25, 0, −2.5], [0, 25, 1.25]], Σ = 4e-4·I, so
// Σ₂ = 4e-4·J Jᵀ + 0.3 I = [[0.5525, −0.00125], [−0.00125, 0.550625]].
TEST(RasterReference, OffAxisCovariance) {
  const raster::Camera cam = make_camera(33, 33, 50);
  GaussiansD g;
  add_iso(g, {0.2, -0.1, 2}, 0.02, 0.8, {1, 1, 1});
  const ProjectedRef p = project_reference(cam, g)[0];
  EXPECT_NEAR(p.u, 21.5, kTol);
  EXPECT_NEAR(p.v, 14.0, kTol);
  EXPECT_NEAR(p.cov2d[0], 0.5525, kTol);
  EXPECT_NEAR(p.cov2d[1], -0.00125, kTol);
  EXPECT_NEAR(p.cov2d[2], 0.550625, kTol);
  const double det = 0.5525 * 0.550625 - 0.00125 * 0.00125;
  EXPECT_NEAR(p.conic[0], 0.550625 / det, kTol);
  EXPECT_NEAR(p.conic[1], 0.00125 / det, kTol);
  EXPECT_NEAR(p.conic[2], 0.5525 / det, kTol);
}

// q = 90° about z maps the local x axis to y: scales (0.04, 0.01, 0.02) give Σ = diag(1e-4, 16e-4, 4e-4)
// and on the axis at z = 2 with f = 50: Σ₂ = diag(625e-4 + 0.3, 625·16e-4 + 0.3).
TEST(RasterReference, RotatedAnisotropic) {
  const raster::Camera cam = make_camera(33, 33, 50);
  GaussiansD g;
  const double h = std::sqrt(0.5);
  add(g, {0, 0, 2}, {h, 0, 0, h}, {0.04, 0.01, 0.02}, 0.8, {1, 1, 1});
  const ProjectedRef p = project_reference(cam, g)[0];
  EXPECT_NEAR(p.cov2d[0], 0.3625, kTol);
  EXPECT_NEAR(p.cov2d[1], 0.0, kTol);
  EXPECT_NEAR(p.cov2d[2], 1.3, kTol);
}

TEST(RasterReference, FrontOccludesBack) {
  const raster::Camera cam = make_camera(33, 33, 50);
  GaussiansD g;
  add_iso(g, {0, 0, 3}, 0.02, 0.9, {1, 0, 0});  // index 0, behind
  add_iso(g, {0, 0, 2}, 0.02, 0.9, {0, 1, 0});  // index 1, in front
  RenderOptions opt;
  opt.record_contributors = true;
  const RenderRef r = render_reference(cam, g, kBg, opt);
  const size_t c = px(r, 16, 16);
  EXPECT_EQ(r.contributors[c], (std::vector<int>{1, 0}));
  EXPECT_NEAR(r.color[3 * c + 0], 0.1 * 0.9 + 0.01 * kBg[0], kTol);
  EXPECT_NEAR(r.color[3 * c + 1], 0.9 + 0.01 * kBg[1], kTol);
  EXPECT_NEAR(r.depth[c], 2 * 0.9 + 3 * 0.09, kTol);
  EXPECT_NEAR(r.alpha[c], 0.99, kTol);
}

TEST(RasterReference, DepthTiesGoByIndex) {
  const raster::Camera cam = make_camera(33, 33, 50);
  for (int first : {0, 1}) {
    GaussiansD g;
    const std::vector<double> red = {1, 0, 0}, green = {0, 1, 0};
    add_iso(g, {0, 0, 2}, 0.02, 0.9, first == 0 ? red : green);
    add_iso(g, {0, 0, 2}, 0.02, 0.9, first == 0 ? green : red);
    RenderOptions opt;
    opt.record_contributors = true;
    const RenderRef r = render_reference(cam, g, kBg, opt);
    const size_t c = px(r, 16, 16);
    EXPECT_EQ(r.contributors[c], (std::vector<int>{0, 1}));
    const double want_red = first == 0 ? 0.9 : 0.09;
    EXPECT_NEAR(r.color[3 * c + 0], want_red + 0.01 * kBg[0], kTol) << "first = " << first;
  }
}

// Opaque stack: α is capped at 0.99, so T = 0.01 after one and 1e-4 (a hair above, in double) after
// two; the third would give T·0.01 < 1e-4, so the pixel stops before it.
TEST(RasterReference, TransmittanceStop) {
  const raster::Camera cam = make_camera(33, 33, 50);
  const double t1 = 1 * (1 - 0.99), t2 = t1 * (1 - 0.99);
  ASSERT_GE(t2, 1e-4);
  ASSERT_LT(t2 * (1 - 0.99), 1e-4);
  std::vector<double> third_colors = {0.0, 1.0};
  std::vector<double> seen;
  for (double c3 : third_colors) {
    GaussiansD g;
    add_iso(g, {0, 0, 2}, 0.02, 0.999, {1, 0, 0});
    add_iso(g, {0, 0, 3}, 0.02, 0.999, {0, 1, 0});
    add_iso(g, {0, 0, 4}, 0.02, 0.999, {0, 0, c3});
    add_iso(g, {0, 0, 5}, 0.02, 0.999, {0, 0, c3});
    RenderOptions opt;
    opt.record_contributors = true;
    const RenderRef r = render_reference(cam, g, kBg, opt);
    const size_t c = px(r, 16, 16);
    EXPECT_EQ(r.count[c], 2);
    EXPECT_EQ(r.contributors[c], (std::vector<int>{0, 1}));
    EXPECT_EQ(r.final_t[c], t2);
    EXPECT_NEAR(r.color[3 * c + 0], 0.99 + t2 * kBg[0], kTol);
    EXPECT_NEAR(r.color[3 * c + 1], t1 * 0.99 + t2 * kBg[1], kTol);
    EXPECT_NEAR(r.depth[c], 2 * 0.99 + 3 * t1 * 0.99, kTol);
    seen.push_back(r.color[3 * c + 2]);
  }
  EXPECT_EQ(seen[0], seen[1]);  // what lies behind the stop never shows
}

TEST(RasterReference, EmptySceneIsBackground) {
  const raster::Camera cam = make_camera(5, 3, 4);
  GaussiansD g;
  const RenderRef r = render_reference(cam, g, kBg);
  for (size_t p = 0; p < 15; ++p) {
    EXPECT_EQ(r.alpha[p], 0.0);
    EXPECT_EQ(r.depth[p], 0.0);
    EXPECT_EQ(r.count[p], 0);
    EXPECT_EQ(r.final_t[p], 1.0);
    for (int c = 0; c < 3; ++c) EXPECT_EQ(r.color[3 * p + c], kBg[c]);
  }
}

TEST(RasterReference, NearCulling) {
  raster::Camera cam = make_camera(33, 33, 50);
  GaussiansD g;
  add_iso(g, {0, 0, 0.005}, 0.0001, 0.9, {1, 1, 1});  // below the default near 0.01
  add_iso(g, {0, 0, -1}, 0.02, 0.9, {1, 1, 1});       // behind the camera
  add_iso(g, {0, 0, 0.4}, 0.02, 0.9, {1, 1, 1});
  auto pr = project_reference(cam, g);
  EXPECT_EQ(pr[0].cull, CullReason::kNear);
  EXPECT_EQ(pr[1].cull, CullReason::kNear);
  EXPECT_TRUE(pr[2].visible);
  cam.near = 0.5;
  pr = project_reference(cam, g);
  EXPECT_EQ(pr[2].cull, CullReason::kNear);
  const RenderRef r = render_reference(cam, g, kBg);
  EXPECT_EQ(r.alpha[px(r, 16, 16)], 0.0);
}

// 1/255 = 0.0039216: o = 0.0039 is culled, o = 0.004 draws α = 0.004 at its centre pixel only
// (half-width sqrt(2·ln 1.02·0.55) = 0.148).
TEST(RasterReference, LowOpacityCulled) {
  const raster::Camera cam = make_camera(33, 33, 50);
  GaussiansD g;
  add_iso(g, {0, 0, 2}, 0.02, 0.0039, {1, 1, 1});
  add_iso(g, {0, 0, 2.5}, 0.02 * 1.25, 0.004, {1, 1, 1});
  const auto pr = project_reference(cam, g);
  EXPECT_EQ(pr[0].cull, CullReason::kOpacity);
  ASSERT_TRUE(pr[1].visible);
  EXPECT_EQ(pr[1].x_min, 16);
  EXPECT_EQ(pr[1].x_max, 16);
  const RenderRef r = render_reference(cam, g, kBg);
  EXPECT_NEAR(r.alpha[px(r, 16, 16)], 0.004, kTol);
  EXPECT_EQ(r.count[px(r, 16, 16)], 1);
  EXPECT_EQ(r.count[px(r, 17, 16)], 0);
}

// Half-width 2.419 at z = 2, σ = 0.02: centre u = −3 leaves [−5.42, −0.58], no pixel centre, culled;
// u = −1.5 reaches centre 0.5 of column 0.
TEST(RasterReference, OffScreenCulled) {
  const raster::Camera cam = make_camera(33, 33, 50);
  GaussiansD g;
  auto x_for_u = [](double u) { return (u - 16.5) / 50 * 2; };
  add_iso(g, {x_for_u(-50), 0, 2}, 0.02, 0.8, {1, 1, 1});
  add_iso(g, {x_for_u(-3), 0, 2}, 0.02, 0.8, {1, 1, 1});
  add_iso(g, {x_for_u(-1.5), 0, 2}, 0.02, 0.8, {1, 1, 1});
  add_iso(g, {0, 1e6, 2}, 0.02, 0.8, {1, 1, 1});  // centre far below: no int overflow
  const auto pr = project_reference(cam, g);
  EXPECT_EQ(pr[0].cull, CullReason::kOffImage);
  EXPECT_EQ(pr[1].cull, CullReason::kOffImage);
  ASSERT_TRUE(pr[2].visible);
  EXPECT_EQ(pr[2].x_min, 0);
  EXPECT_EQ(pr[2].x_max, 0);
  EXPECT_EQ(pr[3].cull, CullReason::kOffImage);
  const RenderRef r = render_reference(cam, g, kBg);
  EXPECT_NEAR(r.alpha[px(r, 0, 16)], 0.8 * std::exp(-0.5 * 4 / pr[2].cov2d[0]), kTol);
  EXPECT_EQ(r.alpha[px(r, 1, 16)], 0.0);  // d = 3 there: below 1/255
}

TEST(RasterReference, OnePixelImage) {
  raster::Camera cam = make_camera(1, 1, 2);
  GaussiansD g;
  add_iso(g, {0, 0, 1}, 0.1, 0.7, {0.2, 0.4, 0.6});
  const RenderRef r = render_reference(cam, g, kBg);
  ASSERT_EQ(r.alpha.size(), 1u);
  EXPECT_NEAR(r.alpha[0], 0.7, kTol);
  EXPECT_NEAR(r.color[1], 0.7 * 0.4 + 0.3 * 0.2, kTol);
  EXPECT_NEAR(r.depth[0], 0.7, kTol);
}

// Ragged 17x23 image, a rotated anisotropic Gaussian: every pixel against the closed form of step 6,
// the rectangle against its definition, and every receiving pixel inside the rectangle.
TEST(RasterReference, RaggedImageMatchesClosedForm) {
  raster::Camera cam = make_camera(17, 23, 20);
  cam.cx = 7.3;
  cam.cy = 12.1;
  GaussiansD g;
  const Eigen::Quaterniond q = Eigen::Quaterniond(Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()));
  add(g, {0.1, -0.2, 2.5}, {q.w(), q.x(), q.y(), q.z()}, {0.3, 0.08, 0.15}, 0.6, {1, 0.5, 0.25});
  const ProjectedRef p = project_reference(cam, g)[0];
  ASSERT_TRUE(p.visible);
  const RenderRef r = render_reference(cam, g, kBg);
  int receiving = 0;
  for (int j = 0; j < cam.height; ++j) {
    for (int i = 0; i < cam.width; ++i) {
      const double d0 = p.u - (i + 0.5), d1 = p.v - (j + 0.5);
      const double raw = 0.6 * std::exp(-0.5 * (p.conic[0] * d0 * d0 + p.conic[2] * d1 * d1) - p.conic[1] * d0 * d1);
      const double want = raw >= 1 / 255.0 ? std::min(raw, 0.99) : 0.0;
      EXPECT_NEAR(r.alpha[px(r, i, j)], want, kTol) << "pixel " << i << "," << j;
      const bool in_x = std::abs(i + 0.5 - p.u) <= p.half_w, in_y = std::abs(j + 0.5 - p.v) <= p.half_h;
      EXPECT_EQ(i >= p.x_min && i <= p.x_max, in_x) << "column " << i;
      EXPECT_EQ(j >= p.y_min && j <= p.y_max, in_y) << "row " << j;
      if (want > 0) {
        ++receiving;
        EXPECT_TRUE(in_x && in_y) << "pixel " << i << "," << j << " receives α outside the box";
      }
    }
  }
  EXPECT_GT(receiving, 20);
}

TEST(RasterReference, UnnormalisedQuaternionRendersTheSame) {
  raster::Camera cam = make_camera(17, 13, 15);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1, 1);
  GaussiansD a;
  a.color_mode = raster::ColorMode::sh(1);
  for (int k = 0; k < 4; ++k) {
    Eigen::Vector4d q(u(rng), u(rng), u(rng), u(rng));
    q.normalize();
    std::vector<double> col(12);
    for (double& c : col) c = u(rng);
    add(a, {0.3 * u(rng), 0.3 * u(rng), 2 + u(rng)}, q, {0.2, 0.05, 0.1}, 0.7, col);
  }
  GaussiansD b = a;
  for (size_t k = 0; k < b.quats.size(); ++k) b.quats[k] *= (k / 4 % 2 ? -2.7 : 0.3);
  const RenderRef ra = render_reference(cam, a, kBg), rb = render_reference(cam, b, kBg);
  for (size_t k = 0; k < ra.color.size(); ++k) EXPECT_NEAR(ra.color[k], rb.color[k], kTol);
  for (size_t k = 0; k < ra.alpha.size(); ++k) EXPECT_NEAR(ra.alpha[k], rb.alpha[k], kTol);
}

// Camera at world (0, 0, −5) looking down +z: the view direction to μ = (0, 0, −3) is +z, so degree 1
// gives C0·dc + C1·sh[2] + 0.5 (the sign would flip if the direction started at the world origin).
TEST(RasterReference, ShDegreesZeroAndOneOnAxis) {
  raster::Camera cam = make_camera(9, 9, 10);
  cam.world_to_camera(2, 3) = 5;
  GaussiansD g0;
  g0.color_mode = raster::ColorMode::sh(0);
  add_iso(g0, {0, 0, -3}, 0.1, 0.5, {0.3, -0.2, 1.1});
  const ProjectedRef p0 = project_reference(cam, g0)[0];
  EXPECT_NEAR(p0.depth, 2, kTol);
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(p0.color[c], kShC0 * g0.colors[c] + 0.5, kTol);

  GaussiansD g1;
  g1.color_mode = raster::ColorMode::sh(1);
  std::vector<double> sh(12);
  for (size_t k = 0; k < sh.size(); ++k) sh[k] = 0.1 * static_cast<double>(k) - 0.4;
  add_iso(g1, {0, 0, -3}, 0.1, 0.5, sh);
  const ProjectedRef p1 = project_reference(cam, g1)[0];
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(p1.color[c], kShC0 * sh[c] + kShC1 * sh[6 + c] + 0.5, kTol);
}

// A camera looking down world +x: direction (1, 0, 0), where the basis is C0, −C1 (k = 3),
// −C2[2] (k = 6), C2[4] (k = 8), −C3[4] (k = 13), C3[6] (k = 15), and 0 elsewhere.
TEST(RasterReference, ShDegreeThreeAlongX) {
  raster::Camera cam = make_camera(9, 9, 10);
  Eigen::Matrix3d rot;
  rot << 0, 1, 0,  // camera x = world y
      0, 0, 1,     // camera y = world z
      1, 0, 0;     // camera z = world x
  cam.world_to_camera.topLeftCorner<3, 3>() = rot;
  GaussiansD g;
  g.color_mode = raster::ColorMode::sh(3);
  std::vector<double> sh(48);
  for (size_t k = 0; k < sh.size(); ++k) sh[k] = std::sin(1.0 + static_cast<double>(k));
  add_iso(g, {2, 0, 0}, 0.1, 0.5, sh);
  const ProjectedRef p = project_reference(cam, g)[0];
  ASSERT_TRUE(p.visible);
  for (int c = 0; c < 3; ++c) {
    auto s = [&](int k) { return sh[3 * k + c]; };
    const double want =
        kShC0 * s(0) - kShC1 * s(3) - kShC2[2] * s(6) + kShC2[4] * s(8) - kShC3[4] * s(13) + kShC3[6] * s(15) + 0.5;
    EXPECT_NEAR(p.color[c], std::max(want, 0.0), kTol) << "channel " << c;
  }
}

// Independent check of the constants and polynomials: the 16 functions are orthonormal on the sphere
// (midpoint rule in z, which is polynomial of degree <= 6, times an exact uniform rule in φ).
TEST(RasterReference, ShBasisIsOrthonormal) {
  const int nz = 400, nphi = 16;
  Eigen::Matrix<double, 16, 16> gram = Eigen::Matrix<double, 16, 16>::Zero();
  const double pi = 3.14159265358979323846;
  for (int a = 0; a < nz; ++a) {
    const double z = -1 + (a + 0.5) * 2.0 / nz, r = std::sqrt(1 - z * z);
    for (int b = 0; b < nphi; ++b) {
      const double phi = 2 * pi * b / nphi;
      const auto y = sh_basis(3, {r * std::cos(phi), r * std::sin(phi), z});
      for (int i = 0; i < 16; ++i)
        for (int j = 0; j < 16; ++j) gram(i, j) += y[i] * y[j] * (2.0 / nz) * (2 * pi / nphi);
    }
  }
  EXPECT_LT((gram - Eigen::Matrix<double, 16, 16>::Identity()).cwiseAbs().maxCoeff(), 1e-4);
}

TEST(RasterReference, ShBasisGradientMatchesDifferences) {
  const std::array<double, 3> d = {0.3, -0.5, 0.7};
  const auto g = sh_basis_grad(3, d);
  for (int a = 0; a < 3; ++a) {
    auto dp = d, dm = d;
    dp[a] += 1e-6;
    dm[a] -= 1e-6;
    const auto yp = sh_basis(3, dp), ym = sh_basis(3, dm);
    for (int k = 0; k < 16; ++k) EXPECT_NEAR(g[k][a], (yp[k] - ym[k]) / 2e-6, 1e-8) << "k " << k << " axis " << a;
  }
}

TEST(RasterReference, NegativeShColourClampsAtZero) {
  raster::Camera cam = make_camera(9, 9, 10);
  GaussiansD g;
  g.color_mode = raster::ColorMode::sh(0);
  add_iso(g, {0, 0, 2}, 0.1, 0.5, {1.0, -5.0, -1.7724538509055159});  // last: C0·dc = −0.5 exactly-ish
  const ProjectedRef p = project_reference(cam, g)[0];
  EXPECT_NEAR(p.color[0], kShC0 + 0.5, kTol);
  EXPECT_EQ(p.color[1], 0.0);
  EXPECT_TRUE(p.color_clamped[1]);
  EXPECT_FALSE(p.color_clamped[0]);
  EXPECT_NEAR(p.color[2], 0.0, 1e-12);
  // No gradient through the clamped channel.
  const size_t npix = 81;
  std::vector<double> wc(npix * 3, 1.0);
  const GradsRef gr = backward_reference(cam, g, kBg, wc, {}, {});
  EXPECT_NE(gr.colors[0], 0.0);
  EXPECT_EQ(gr.colors[1], 0.0);
}

TEST(RasterReference, FeatureChannelsAreRaw) {
  raster::Camera cam = make_camera(3, 3, 4);
  GaussiansD g;
  g.color_mode = raster::ColorMode::features(5);
  add_iso(g, {0, 0, 1}, 0.2, 0.5, {-2, -1, 0, 1, 2});
  const std::vector<double> bg = {1, 2, 3, 4, 5};
  const RenderRef r = render_reference(cam, g, bg);
  EXPECT_EQ(r.channels, 5);
  ASSERT_EQ(r.color.size(), 45u);
  const size_t c = 4;  // pixel (1, 1) holds the centre (1.5, 1.5)
  for (int ch = 0; ch < 5; ++ch) EXPECT_NEAR(r.color[5 * c + ch], 0.5 * (ch - 2) + 0.5 * bg[ch], kTol);
}

void expect_throw_containing(const std::function<void()>& f, const std::string& needle) {
  try {
    f();
    ADD_FAILURE() << "no exception, expected one containing '" << needle << "'";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

TEST(RasterReference, RejectsBadInput) {
  const raster::Camera cam = make_camera(9, 9, 10);
  GaussiansD g;
  add_iso(g, {0, 0, 2}, 0.1, 0.5, {1, 1, 1});
  GaussiansD bad = g;
  bad.means.pop_back();
  expect_throw_containing([&] { project_reference(cam, bad); }, "field 'means' has 2 values, expected n*3 = 3");
  bad = g;
  bad.scales[1] = std::nan("");
  expect_throw_containing([&] { project_reference(cam, bad); }, "field 'scales'[1] is nan");
  bad = g;
  bad.quats = {0, 0, 0, 0};
  expect_throw_containing([&] { project_reference(cam, bad); }, "expected a non-zero quaternion");
  bad = g;
  bad.color_mode = raster::ColorMode::sh(4);
  expect_throw_containing([&] { project_reference(cam, bad); }, "sh_degree' is 4, expected 0..3");
  raster::Camera c2 = cam;
  c2.near = 0;
  expect_throw_containing([&] { project_reference(c2, g); }, "Camera: field 'near' is 0");
  c2 = cam;
  c2.width = 0;
  expect_throw_containing([&] { render_reference(c2, g, kBg); }, "Camera: field 'width' is 0");
  expect_throw_containing([&] { render_reference(cam, g, {0, 0}); }, "background has 2 values, expected 3");
  expect_throw_containing([&] { backward_reference(cam, g, kBg, {}, {1.0}, {}); },
                          "dL_dalpha has 1 values, expected 81 or 0");
}

TEST(RasterReference, ToDoubleCopiesEveryField) {
  raster::Gaussians f;
  f.color_mode = raster::ColorMode::sh(1);
  f.resize(2);
  for (size_t k = 0; k < f.colors.size(); ++k) f.colors[k] = 0.25f * static_cast<float>(k);
  f.means[5] = 1.5f;
  f.quats[4] = 1;
  f.scales[2] = 0.125f;
  f.opacities[1] = 0.75f;
  const GaussiansD d = to_double(f);
  EXPECT_EQ(d.size(), 2u);
  EXPECT_EQ(d.color_mode.sh_degree, 1);
  EXPECT_EQ(d.colors.size(), 24u);
  EXPECT_EQ(d.colors[23], 0.25 * 23);
  EXPECT_EQ(d.means[5], 1.5);
  EXPECT_EQ(d.quats[4], 1.0);
  EXPECT_EQ(d.scales[2], 0.125);
  EXPECT_EQ(d.opacities[1], 0.75);
}

}  // namespace
}  // namespace handsplat::ref

// The binned mode (used to time the reference in bench/bench_raster.cpp) must give the same image.
TEST(RasterReferenceBinned, EqualsBruteForce) {
  using namespace handsplat;
  raster::Camera cam;
  cam.width = 53;
  cam.height = 38;
  cam.fx = cam.fy = 50;
  cam.cx = 26;
  cam.cy = 19;
  std::mt19937 rng(4);
  std::uniform_real_distribution<double> u(-1, 1);
  ref::GaussiansD g;
  g.color_mode = raster::ColorMode::features(3);
  g.resize(300);
  for (size_t i = 0; i < g.size(); ++i) {
    g.means[i * 3 + 0] = 1.5 * u(rng);
    g.means[i * 3 + 1] = 1.2 * u(rng);
    g.means[i * 3 + 2] = 3 + u(rng);
    for (int k = 0; k < 4; ++k) g.quats[i * 4 + k] = u(rng) + (k == 0 ? 2 : 0);
    for (int k = 0; k < 3; ++k) g.scales[i * 3 + k] = 0.02 + 0.1 * std::abs(u(rng));
    g.opacities[i] = 0.5 + 0.49 * u(rng);
    for (int k = 0; k < 3; ++k) g.colors[i * 3 + k] = 0.5 + 0.5 * u(rng);
  }
  ref::RenderOptions binned;
  binned.binned = true;
  const auto a = ref::render_reference(cam, g, {0.1, 0.2, 0.3});
  const auto b = ref::render_reference(cam, g, {0.1, 0.2, 0.3}, binned);
  EXPECT_EQ(a.color, b.color);
  EXPECT_EQ(a.alpha, b.alpha);
  EXPECT_EQ(a.depth, b.depth);
  EXPECT_EQ(a.count, b.count);
}
