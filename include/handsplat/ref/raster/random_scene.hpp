// Seeded random Gaussian scenes shared by the rasterizer tests, benchmarks and `handsplat selftest`: the benchmark
// distribution of docs/rasterizer.md, "Performance" (means uniform in the frustum of a 60° camera at depths
// 2-6 m, log-scales uniform in [-4, -1.5], opacity logits N(0, 2), random quaternions, RGB or SH).
#pragma once

#include <cmath>
#include <random>

#include "handsplat/raster/camera.hpp"
#include "handsplat/raster/gaussians.hpp"

namespace handsplat::ref {

struct SceneSpec {
  size_t count = 100;
  int width = 64, height = 48;
  double fov_deg = 60.0;  // horizontal
  double z_min = 2.0, z_max = 6.0;
  double log_scale_min = -4.0, log_scale_max = -1.5;
  double opacity_logit_sigma = 2.0;
  raster::ColorMode color = raster::ColorMode::features(3);
  double frustum_margin = 1.0;  // > 1 scatters some Gaussians outside the view
  unsigned seed = 1;
};

inline raster::Camera scene_camera(const SceneSpec& s) {
  raster::Camera c;
  c.width = s.width;
  c.height = s.height;
  c.fx = c.fy = 0.5 * s.width / std::tan(0.5 * s.fov_deg * M_PI / 180.0);
  c.cx = 0.5 * s.width;
  c.cy = 0.5 * s.height;
  // A camera not at the origin, slightly rotated, so world-to-camera is exercised.
  const double a = 0.1;
  Eigen::Matrix3d R;
  R << std::cos(a), 0, std::sin(a), 0, 1, 0, -std::sin(a), 0, std::cos(a);
  const Eigen::Vector3d centre(0.2, -0.1, -0.3);
  c.world_to_camera.setIdentity();
  c.world_to_camera.topLeftCorner<3, 3>() = R;
  c.world_to_camera.topRightCorner<3, 1>() = -R * centre;
  return c;
}

inline raster::Gaussians random_scene(const SceneSpec& s, const raster::Camera& cam) {
  std::mt19937 rng(s.seed);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  std::normal_distribution<double> normal(0.0, 1.0);
  raster::Gaussians g;
  g.color_mode = s.color;
  g.resize(s.count);
  const Eigen::Matrix3d R = cam.rotation();
  const Eigen::Vector3d t = cam.translation();
  for (size_t i = 0; i < s.count; ++i) {
    const double z = s.z_min + (s.z_max - s.z_min) * u01(rng);
    const double x = (u01(rng) * 2 - 1) * s.frustum_margin * (cam.width * 0.5 / cam.fx) * z;
    const double y = (u01(rng) * 2 - 1) * s.frustum_margin * (cam.height * 0.5 / cam.fy) * z;
    const Eigen::Vector3d world = R.transpose() * (Eigen::Vector3d(x, y, z) - t);
    for (int k = 0; k < 3; ++k) g.means[i * 3 + k] = static_cast<float>(world[k]);
    Eigen::Vector4d q(normal(rng), normal(rng), normal(rng), normal(rng));
    q.normalize();
    for (int k = 0; k < 4; ++k) g.quats[i * 4 + k] = static_cast<float>(q[k]);
    for (int k = 0; k < 3; ++k)
      g.scales[i * 3 + k] =
          static_cast<float>(std::exp(s.log_scale_min + (s.log_scale_max - s.log_scale_min) * u01(rng)));
    g.opacities[i] = static_cast<float>(1.0 / (1.0 + std::exp(-s.opacity_logit_sigma * normal(rng))));
    const int cf = s.color.floats_per_gaussian();
    for (int k = 0; k < cf; ++k) {
      const bool dc = s.color.kind == raster::ColorKind::kFeatures || k < 3;
      // SH: dc so that colour = 0.28·dc + 0.5 lands in [0, 1]; higher bands small.
      g.colors[i * cf + k] = static_cast<float>(
          dc ? (s.color.kind == raster::ColorKind::kSh ? (u01(rng) - 0.5) * 3.0 : u01(rng)) : 0.3 * normal(rng));
    }
  }
  return g;
}

}  // namespace handsplat::ref
