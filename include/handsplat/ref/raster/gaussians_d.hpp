// Double-precision copy of raster::Gaussians: the input of the rasterizer references
// (project_gaussians.hpp, rasterize.hpp), which finite-difference tests perturb field by field.
#pragma once

#include <vector>

#include "handsplat/raster/camera.hpp"
#include "handsplat/raster/gaussians.hpp"

namespace handsplat::ref {

// Same fields, shapes and meaning as raster::Gaussians, in double.
struct GaussiansD {
  raster::ColorMode color_mode;
  std::vector<double> means;      // [n, 3] world space
  std::vector<double> quats;      // [n, 4] (w, x, y, z), raw: normalised inside, gradients w.r.t. these
  std::vector<double> scales;     // [n, 3] standard deviations
  std::vector<double> opacities;  // [n]
  std::vector<double> colors;     // [n, color_mode.floats_per_gaussian()], SH: [coeff][channel]

  size_t size() const { return opacities.size(); }
  void resize(size_t n);
};

GaussiansD to_double(const raster::Gaussians& g);

// Throws std::runtime_error naming the field, the index, what was found and what was expected:
// a colour mode out of range, a field of the wrong length, a non-finite value, a zero quaternion.
void validate(const GaussiansD& g);
// Same for the camera: positive size, finite positive focal lengths, finite centre, near > 0.
void validate(const raster::Camera& camera);

}  // namespace handsplat::ref
