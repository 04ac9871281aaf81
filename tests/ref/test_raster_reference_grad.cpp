// Gradients of the double-precision rasterizer reference (backward_reference and
// project_backward_reference in rasterize.hpp / project_gaussians.hpp) against central finite
// differences of render_reference, for every parameter group and colour mode.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <random>
#include <sstream>
#include <string>

#include "handsplat/ref/raster/rasterize.hpp"
#include "handsplat/ref/raster/spherical_harmonics.hpp"
#include "handsplat/render_contract.h"
#include "support/finite_diff.hpp"

namespace handsplat::ref {
namespace {

// Central differences with step kStep·max(1, |x|) have truncation error ~h²·L''' and rounding
// ~1e-16·|L|/h, both below 1e-8 here; the tolerance leaves two orders of headroom.
constexpr double kStep = 1e-6;
constexpr double kRtol = 1e-5;
constexpr double kAtol = 1e-7;
// No decision of the contract may flip under a step: every raw α stays this far (relative) from
// 1/255 and 0.99, every T·(1 − α) from 1e-4, every |x/z| from the clamp bound, every SH value from 0
// (absolute), and depths this far apart. A step moves these by ~1e-5 relative at most.
constexpr double kMargin = 1e-3;

struct Scene {
  raster::Camera cam;
  GaussiansD g;
  std::vector<double> bg, wc, wa, wd;
};

struct Stats {
  bool ok = true;
  std::string why;
  int composited = 0, stopped_pixels = 0, capped = 0, clamp_x = 0, clamp_y = 0, color_clamped = 0;
  int edge_composited = 0;  // pixels receiving a Gaussian whose 1.3 clamp binds
};

Stats check_margins(const Scene& s) {
  Stats st;
  auto bad = [&](const std::string& w) {
    if (st.ok) st.why = w;
    st.ok = false;
  };
  const auto pr = project_reference(s.cam, s.g);
  const double lim_x = HANDSPLAT_FRUSTUM_CLAMP * s.cam.width / (2 * s.cam.fx),
               lim_y = HANDSPLAT_FRUSTUM_CLAMP * s.cam.height / (2 * s.cam.fy);
  std::vector<int> order;
  for (size_t i = 0; i < pr.size(); ++i) {
    if (!pr[i].visible) continue;
    order.push_back(static_cast<int>(i));
    const double rx = std::abs(pr[i].p[0] / pr[i].p[2]), ry = std::abs(pr[i].p[1] / pr[i].p[2]);
    if (std::abs(rx / lim_x - 1) < kMargin || std::abs(ry / lim_y - 1) < kMargin) bad("x/z or y/z at the clamp");
    st.clamp_x += pr[i].clamp_x;
    st.clamp_y += pr[i].clamp_y;
    for (size_t k = 0; k < i; ++k)
      if (pr[k].visible && std::abs(pr[k].depth - pr[i].depth) < kMargin) bad("depth tie");
    if (s.g.color_mode.kind == raster::ColorKind::kSh) {
      const Eigen::Vector3d d =
          Eigen::Vector3d(s.g.means[3 * i], s.g.means[3 * i + 1], s.g.means[3 * i + 2]) - s.cam.centre();
      const auto y = sh_basis(s.g.color_mode.sh_degree, {d.x() / d.norm(), d.y() / d.norm(), d.z() / d.norm()});
      for (int c = 0; c < 3; ++c) {
        double val = 0.5;
        for (int k = 0; k < s.g.color_mode.sh_coeffs(); ++k)
          val += y[k] * s.g.colors[s.g.color_mode.floats_per_gaussian() * i + 3 * k + c];
        if (std::abs(val) < kMargin) bad("SH colour at 0");
        st.color_clamped += val < 0;
      }
    }
  }
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return pr[a].depth < pr[b].depth; });
  for (int j = 0; j < s.cam.height; ++j) {
    for (int i = 0; i < s.cam.width; ++i) {
      double t = 1;
      bool edge = false;
      for (int id : order) {
        const ProjectedRef& p = pr[id];
        const double d0 = p.u - (i + 0.5), d1 = p.v - (j + 0.5);
        const double raw =
            s.g.opacities[id] * std::exp(-0.5 * (p.conic[0] * d0 * d0 + p.conic[2] * d1 * d1) - p.conic[1] * d0 * d1);
        if (std::abs(raw / HANDSPLAT_ALPHA_MIN - 1) < kMargin) bad("α at 1/255");
        if (std::abs(raw / HANDSPLAT_ALPHA_MAX - 1) < kMargin) bad("α at 0.99");
        const double alpha = std::min(raw, HANDSPLAT_ALPHA_MAX);
        if (alpha < HANDSPLAT_ALPHA_MIN) continue;
        const double next = t * (1 - alpha);
        if (std::abs(next / HANDSPLAT_T_MIN - 1) < kMargin) bad("T at 1e-4");
        if (next < HANDSPLAT_T_MIN) {
          ++st.stopped_pixels;
          break;
        }
        ++st.composited;
        st.capped += raw > HANDSPLAT_ALPHA_MAX;
        edge = edge || p.clamp_x || p.clamp_y;
        t = next;
      }
      st.edge_composited += edge;
    }
  }
  return st;
}

raster::Camera small_camera() {
  raster::Camera c;
  c.width = 13;
  c.height = 11;
  c.fx = 12;
  c.fy = 11;
  c.cx = 6.3;
  c.cy = 5.7;
  const Eigen::Matrix3d r = Eigen::AngleAxisd(0.3, Eigen::Vector3d(0.2, 1, 0.3).normalized()).toRotationMatrix();
  c.world_to_camera.topLeftCorner<3, 3>() = r;
  c.world_to_camera.topRightCorner<3, 1>() = Eigen::Vector3d(0.1, -0.2, 0.5);
  return c;
}

// Adds a Gaussian given in camera space by its pixel centre, depth and pixel-space σ per axis.
void add_gaussian(Scene& s, std::mt19937& rng, double u, double v, double z, double sigma_px, double o) {
  std::uniform_real_distribution<double> uni(-1, 1);
  const Eigen::Vector3d p((u - s.cam.cx) / s.cam.fx * z, (v - s.cam.cy) / s.cam.fy * z, z);
  const Eigen::Vector3d mu = s.cam.rotation().transpose() * (p - s.cam.translation());
  for (int k = 0; k < 3; ++k) s.g.means.push_back(mu[k]);
  Eigen::Vector4d q(uni(rng), uni(rng), uni(rng), uni(rng));
  q *= (1.25 + 0.75 * uni(rng)) / q.norm();  // raw norms in [0.5, 2]
  for (int k = 0; k < 4; ++k) s.g.quats.push_back(q[k]);
  for (int k = 0; k < 3; ++k) s.g.scales.push_back(sigma_px * z / s.cam.fx * (1 + 0.5 * uni(rng)));
  s.g.opacities.push_back(o);
  const raster::ColorMode& m = s.g.color_mode;
  for (int k = 0; k < m.floats_per_gaussian(); ++k) {
    if (m.kind == raster::ColorKind::kFeatures)
      s.g.colors.push_back(0.5 + uni(rng));
    else
      s.g.colors.push_back(k < 3 ? 2.5 * uni(rng) : 0.5 * uni(rng));
  }
}

void add_weights(Scene& s, std::mt19937& rng) {
  std::uniform_real_distribution<double> uni(-1, 1);
  const int nc = s.g.color_mode.output_channels();
  const size_t npix = static_cast<size_t>(s.cam.width) * s.cam.height;
  for (int c = 0; c < nc; ++c) s.bg.push_back(0.5 + 0.5 * uni(rng));
  for (size_t k = 0; k < npix * nc; ++k) s.wc.push_back(uni(rng));
  for (size_t k = 0; k < npix; ++k) s.wa.push_back(uni(rng));
  for (size_t k = 0; k < npix; ++k) s.wd.push_back(uni(rng));
}

// Six ordinary Gaussians plus two past the 1.3 clamp (one in x beyond the right edge, one in y above
// the top) that still reach into the image.
Scene random_scene(raster::ColorMode mode, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> uni(0, 1);
  Scene s;
  s.cam = small_camera();
  s.g.color_mode = mode;
  for (int k = 0; k < 6; ++k)
    add_gaussian(s, rng, 13 * uni(rng), 11 * uni(rng), 2 + 2 * uni(rng), 0.8 + 2.2 * uni(rng), 0.25 + 0.65 * uni(rng));
  // lim_x = 1.3·13/24 = 0.704 → u = 12·0.8 + 6.3 = 15.9; lim_y = 0.65 → v = 11·(−0.75) + 5.7 = −2.55.
  add_gaussian(s, rng, 15.9, 11 * uni(rng), 2 + 2 * uni(rng), 3.5, 0.8);
  add_gaussian(s, rng, 13 * uni(rng), -2.55, 2 + 2 * uni(rng), 3.5, 0.8);
  add_weights(s, rng);
  return s;
}

// Near-opaque Gaussians stacked on pixel centres: the 0.99 cap binds at the centre pixel of the
// first and pixels stop at T·(1 − α) < 1e-4, with more Gaussians behind them.
Scene opaque_scene(unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> uni(0, 1);
  Scene s;
  s.cam = small_camera();
  s.g.color_mode = raster::ColorMode::features(3);
  add_gaussian(s, rng, 6.5, 5.5, 2.0, 12.0, 0.999);
  add_gaussian(s, rng, 6.5 + uni(rng), 5.5 + uni(rng), 2.5, 5.0, 0.995);
  add_gaussian(s, rng, 5.5 + uni(rng), 4.5 + uni(rng), 3.0, 5.0, 0.99);
  for (int k = 0; k < 3; ++k)
    add_gaussian(s, rng, 13 * uni(rng), 11 * uni(rng), 3.5 + uni(rng), 0.8 + 2.2 * uni(rng), 0.3 + 0.6 * uni(rng));
  add_weights(s, rng);
  return s;
}

// The first seed from `seed` whose scene keeps every margin (deterministic).
Scene find_scene(const std::function<Scene(unsigned)>& make, unsigned seed, Stats& st) {
  for (unsigned k = 0; k < 200; ++k) {
    Scene s = make(seed + k);
    st = check_margins(s);
    if (st.ok) {
      std::printf(
          "seed %u: %d composited pairs, %d capped, %d stopped pixels, clamp x/y %d/%d, %d pixels from "
          "clamped Gaussians, %d SH channels below 0\n",
          seed + k, st.composited, st.capped, st.stopped_pixels, st.clamp_x, st.clamp_y, st.edge_composited,
          st.color_clamped);
      return s;
    }
  }
  ADD_FAILURE() << "no scene kept the margins within 200 seeds from " << seed << "; last: " << st.why;
  return make(seed);
}

double loss(const Scene& s, const GaussiansD& g) {
  return loss_weighted(render_reference(s.cam, g, s.bg), s.wc, s.wa, s.wd);
}

// Compares an analytic gradient group with central differences of f; returns the largest
// |fd − an| / (atol + rtol·|an|) so the caller can report it.
double compare_group(const char* name, std::vector<double> GaussiansD::*field, const Scene& s,
                     const std::vector<double>& analytic, const std::function<double(const GaussiansD&)>& f) {
  const std::vector<double>& base = s.g.*field;
  EXPECT_EQ(analytic.size(), base.size()) << name;
  double worst = 0;
  int reported = 0;
  GaussiansD g = s.g;
  for (size_t k = 0; k < base.size() && k < analytic.size(); ++k) {
    const double h = kStep * std::max(1.0, std::abs(base[k]));
    const double fd = test::central_difference([&] { return f(g); }, (g.*field)[k], h), an = analytic[k];
    EXPECT_TRUE(std::isfinite(an)) << name << "[" << k << "] is " << an;
    const double tol = kAtol + kRtol * std::abs(fd);
    worst = std::max(worst, std::abs(fd - an) / tol);
    if (std::abs(fd - an) > tol && reported++ < 4)
      ADD_FAILURE() << name << "[" << k << "]: analytic " << an << ", finite difference " << fd << ", tol " << tol;
  }
  return worst;
}

void check_all_groups(const Scene& s) {
  const GradsRef gr = backward_reference(s.cam, s.g, s.bg, s.wc, s.wa, s.wd);
  auto f = [&](const GaussiansD& g) { return loss(s, g); };
  double worst = 0;
  worst = std::max(worst, compare_group("means", &GaussiansD::means, s, gr.means, f));
  worst = std::max(worst, compare_group("quats", &GaussiansD::quats, s, gr.quats, f));
  worst = std::max(worst, compare_group("scales", &GaussiansD::scales, s, gr.scales, f));
  worst = std::max(worst, compare_group("opacities", &GaussiansD::opacities, s, gr.opacities, f));
  worst = std::max(worst, compare_group("colors", &GaussiansD::colors, s, gr.colors, f));
  ::testing::Test::RecordProperty("worst_error_over_tolerance", std::to_string(worst));
  std::printf("worst |fd - analytic| / tol = %.3g\n", worst);
  // Gradients must not vanish: every visible Gaussian that reaches a pixel moves the loss.
  double norm = 0;
  for (double v : gr.means) norm += v * v;
  EXPECT_GT(norm, 1e-6);
}

TEST(RasterReferenceGrad, Features3) {
  Stats st;
  const Scene s = find_scene([](unsigned k) { return random_scene(raster::ColorMode::features(3), k); }, 100, st);
  EXPECT_GT(st.clamp_x, 0);
  EXPECT_GT(st.clamp_y, 0);
  EXPECT_GT(st.edge_composited, 0);
  check_all_groups(s);
}

TEST(RasterReferenceGrad, Features5) {
  Stats st;
  const Scene s = find_scene([](unsigned k) { return random_scene(raster::ColorMode::features(5), k); }, 200, st);
  EXPECT_GT(st.edge_composited, 0);
  check_all_groups(s);
}

class ShGrad : public ::testing::TestWithParam<int> {};

TEST_P(ShGrad, AllGroups) {
  const int degree = GetParam();
  Stats st;
  const Scene s = find_scene([degree](unsigned k) { return random_scene(raster::ColorMode::sh(degree), k); },
                             300 + 50 * degree, st);
  EXPECT_GT(st.edge_composited, 0);
  EXPECT_GT(st.color_clamped, 0) << "want one SH channel below 0 so its zero gradient is exercised";
  check_all_groups(s);
}

INSTANTIATE_TEST_SUITE_P(Degrees, ShGrad, ::testing::Values(0, 1, 2, 3));

TEST(RasterReferenceGrad, OpaqueStackWithCapAndStop) {
  Stats st;
  const Scene s = find_scene(opaque_scene, 500, st);
  EXPECT_GE(st.capped, 3);
  EXPECT_GE(st.stopped_pixels, 3);
  check_all_groups(s);
}

// The projection's VJP alone, against differences of a random linear functional of its outputs
// (what a separate project_gaussians kernel test compares with).
TEST(RasterReferenceGrad, ProjectionAlone) {
  Stats st;
  const Scene s = find_scene([](unsigned k) { return random_scene(raster::ColorMode::sh(3), k); }, 700, st);
  const auto pr = project_reference(s.cam, s.g);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> uni(-1, 1);
  std::vector<ProjectedGradsRef> w(pr.size());
  for (auto& e : w) {
    e.u = uni(rng);
    e.v = uni(rng);
    e.depth = uni(rng);
    for (double& c : e.conic) c = uni(rng);
    e.opacity = uni(rng);
    e.color = {uni(rng), uni(rng), uni(rng)};
  }
  auto f = [&](const GaussiansD& g) {
    const auto p = project_reference(s.cam, g);
    double sum = 0;
    for (size_t i = 0; i < p.size(); ++i) {
      if (!p[i].visible) continue;
      sum += w[i].u * p[i].u + w[i].v * p[i].v + w[i].depth * p[i].depth + w[i].opacity * g.opacities[i];
      for (int k = 0; k < 3; ++k) sum += w[i].conic[k] * p[i].conic[k] + w[i].color[k] * p[i].color[k];
    }
    return sum;
  };
  const GradsRef gr = project_backward_reference(s.cam, s.g, pr, w);
  compare_group("means", &GaussiansD::means, s, gr.means, f);
  compare_group("quats", &GaussiansD::quats, s, gr.quats, f);
  compare_group("scales", &GaussiansD::scales, s, gr.scales, f);
  compare_group("opacities", &GaussiansD::opacities, s, gr.opacities, f);
  compare_group("colors", &GaussiansD::colors, s, gr.colors, f);
}

}  // namespace
}  // namespace handsplat::ref
