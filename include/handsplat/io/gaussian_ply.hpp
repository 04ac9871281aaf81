// Standard 3DGS PLY scenes: read/write the stored (pre-activation) properties, activate them into
// raster::Gaussians, and map dL/d(activated) back to dL/d(every stored property) for `--grad-out`.
// Partners: host/io/gaussian_ply.cpp, tests/io/test_gaussian_ply.cpp, docs/formats_render.md.
#pragma once

#include <cstddef>
#include <filesystem>
#include <string>
#include <vector>

#include "handsplat/raster/gaussians.hpp"

namespace handsplat::io {

// A vertex table exactly as stored: every property by name, values converted to float.
// Typical properties (reference 3DGS order): x y z nx ny nz f_dc_0..2 f_rest_0..f_rest_{3(K-1)-1}
// opacity scale_0..2 rot_0..3, with opacity a logit, scale a log and rot a raw (w, x, y, z) quaternion.
struct GaussianPly {
  std::vector<std::string> properties;
  std::vector<float> values;  // [count, properties.size()] row-major, raw stored values
  size_t count = 0;
  std::string source;  // the file it came from (or a description), used in error messages

  // Column of `name`, or -1 when absent.
  int index_of(const std::string& name) const;
  // Value of property column `p` of vertex `i`.
  float at(size_t i, size_t p) const { return values[i * properties.size() + p]; }
};

// Reads binary_little_endian, binary_big_endian or ascii PLY 1.0. Any scalar property type is accepted
// (float and double, integer types too) and properties may come in any order. Other elements are allowed
// only after `vertex` (they are ignored) or with count 0. Throws std::runtime_error naming the file and the
// field for: not a PLY, truncated header, unsupported format, list properties in `vertex`, duplicate or
// missing required properties (x y z f_dc_0..2 opacity scale_0..2 rot_0..3), an f_rest count other than
// 0/9/24/45 or with gaps, data shorter than count * stride, and NaN/Inf (property and vertex index).
// count = 0 is a valid, empty scene.
GaussianPly read_gaussian_ply(const std::filesystem::path& path);

// Writes binary_little_endian 1.0 with every property as float, atomically (temp file + rename).
// Rejects a values size other than count * properties.size(), empty/blank/duplicate names and NaN/Inf.
void write_gaussian_ply(const std::filesystem::path& path, const GaussianPly& ply);

// SH degree from the number of f_rest_* properties (0, 9, 24, 45 -> 0..3); throws naming the count.
int sh_degree_of(const GaussianPly& ply);

// Activated Gaussians (ColorMode::sh(degree)): means = xyz, opacities = sigmoid(opacity),
// scales = exp(scale_*), quats = rot_0..3 raw, colors[n][coeff][channel] with coeff 0 = f_dc_c and
// coeff k+1 of channel c = f_rest_{c*(K-1)+k}. Throws if a property is missing or exp overflows.
raster::Gaussians activate(const GaussianPly& ply);

// The inverse of activate for SH Gaussians (nx ny nz written as 0), in the reference property order.
// Opacities must lie in (0, 1) and scales be > 0; throws naming the field and index otherwise.
GaussianPly deactivate(const raster::Gaussians& gaussians);

// dL/d(every stored property of `scene`), same properties, order and count, from dL/d(activated):
// d/d logit = dL/do * o(1-o); d/d log s = dL/ds * s; xyz and rot pass through; f_dc/f_rest gather from
// the coefficient layout; nx ny nz and unknown properties get 0. `activated` must be activate(scene)
// (its opacities and scales are the o and s above). Throws on any size mismatch, naming the field.
GaussianPly stored_gradients(const GaussianPly& scene, const raster::Gaussians& activated,
                             const raster::GaussianGrads& grads);

}  // namespace handsplat::io
