// The pixels where the float rasterizer and the double reference may legitimately disagree because
// some Gaussian sits on a threshold of the render contract (α = 1/255, the 0.99 cap, or the
// T·(1 − α) = 1e-4 stop): comparisons of kernel against reference skip them. Used by the
// rasterizer tests (tests/support/raster_compare.hpp) and `handsplat selftest`.
#pragma once

#include <vector>

#include "handsplat/raster/camera.hpp"
#include "handsplat/ref/raster/gaussians_d.hpp"

namespace handsplat::ref {

// Relative margin within which a double-precision quantity counts as "on" a threshold.
constexpr double kThresholdMargin = 1e-4;

// One flag per pixel, row-major [H, W]: 1 where the pixel is ambiguous.
std::vector<char> ambiguous_pixels(const raster::Camera& camera, const GaussiansD& g);

}  // namespace handsplat::ref
