// Double-precision reference of steps 1-4 of the render contract (projection, 2D covariance, conic,
// box, colour) and its vector-Jacobian product. Partners: kernels/raster/project_gaussians.cl,
// rasterize.hpp (which composites these), tests/ref/test_raster_reference*.cpp.
#pragma once

#include <array>
#include <vector>

#include "handsplat/ref/raster/gaussians_d.hpp"

namespace handsplat::ref {

// Why a Gaussian is not drawn, in the order the tests are made (the first that applies).
enum class CullReason {
  kNone = 0,
  kNear,     // p.z < camera.near
  kDet,      // det(Σ₂) <= 0
  kOpacity,  // o < 1/255
  kOffImage  // the box holds no pixel centre of the image (x_min > x_max or y_min > y_max)
};

struct ProjectedRef {
  bool visible = false;
  CullReason cull = CullReason::kNone;
  // Filled up to the step that culls; later fields stay 0 (colour empty).
  std::array<double, 3> p{};      // camera space, p = R μ + t
  double u = 0, v = 0;            // u = fx·x/z + cx, v = fy·y/z + cy
  double depth = 0;               // p.z
  std::array<double, 3> cov2d{};  // Σ₂ 00, 01, 11 (with the +0.3)
  std::array<double, 3> conic{};  // Σ₂⁻¹ 00, 01, 11
  double half_w = 0, half_h = 0;  // sqrt(2·ln(255·o)·Σ₂₀₀), sqrt(2·ln(255·o)·Σ₂₁₁)
  // Inclusive rectangle of pixels whose centre lies in the box, clamped to the image. Pixel column i
  // is inside when |i + 0.5 − u| <= half_w, i.e. x_min = max(0, ceil(u − half_w − 0.5)) and
  // x_max = min(W − 1, floor(u + half_w − 0.5)); rows likewise with v, half_h, H.
  int x_min = 0, x_max = -1, y_min = 0, y_max = -1;
  bool clamp_x = false, clamp_y = false;  // the 1.3 clamp of x/z (resp. y/z) binds
  std::vector<double> color;              // [output_channels], after SH, +0.5 and clamp (SH mode)
  std::vector<bool> color_clamped;        // SH mode: value + 0.5 < 0, so colour 0 and gradient 0
};

// One entry per Gaussian (culled ones included, visible = false). Validates camera and g.
std::vector<ProjectedRef> project_reference(const raster::Camera& camera, const GaussiansD& g);

// dL/d of the projected quantities of one Gaussian (what the rasterizer's backward produces).
struct ProjectedGradsRef {
  double u = 0, v = 0;
  double depth = 0;               // dL/dp.z through the depth output
  std::array<double, 3> conic{};  // w.r.t. conic 00, 01, 11, with 01 the single scalar in
                                  // power = −½(c₀₀d₀² + c₁₁d₁²) − c₀₁d₀d₁
  double opacity = 0;             // passed through to dL/do
  std::vector<double> color;      // [output_channels], w.r.t. the colour after clamp
};

// dL/d of the raw Gaussian parameters, same shapes as raster::GaussianGrads.
struct GradsRef {
  std::vector<double> means, quats, scales, opacities, colors;
};

// Chain rule from the projected quantities back to the parameters (culled Gaussians get 0).
// `v` has one entry per Gaussian; entries of culled Gaussians are ignored.
GradsRef project_backward_reference(const raster::Camera& camera, const GaussiansD& g,
                                    const std::vector<ProjectedRef>& projected,
                                    const std::vector<ProjectedGradsRef>& v);

}  // namespace handsplat::ref
