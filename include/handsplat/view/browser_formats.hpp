// What `handsplat view` sends the page besides files: posed Gaussians as `.splat` (the 32-byte
// record that Spark, the page's splat renderer, reads as it is) and posed meshes as a small indexed
// binary the page turns into a three.js geometry. Layouts: docs/viewer.md. Partners:
// host/view/browser_formats.cpp, viewer/app/viewer.js, tests/view/test_browser_formats.cpp.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

#include "handsplat/io/mesh_io.hpp"
#include "handsplat/raster/gaussians.hpp"

namespace handsplat::view {

inline constexpr size_t kSplatRecordBytes = 32;
// "HSM1" read as a little-endian uint32: the first word of every mesh message.
inline constexpr uint32_t kMeshMagic = 0x314d5348u;

// One 32-byte record per Gaussian, little-endian: position float32[3]; scale float32[3] (standard
// deviations); colour RGB and opacity as uint8[4] (round(clamp(v, 0, 1) * 255)); rotation (w, x, y, z)
// of the normalised quaternion as uint8[4] (clamp(round(q * 128 + 128), 0, 255)). Needs RGB feature
// colours (ColorMode::features(3), what the agents decode); throws naming what it got otherwise, or
// for a zero quaternion or a non-finite value (with the Gaussian's index).
std::string encode_splat(const raster::Gaussians& gaussians);

// uint32 magic, vertex count V, face count F; float32 positions [V, 3]; uint32 vertex ids [F, 3].
std::string encode_mesh(const io::TriMesh& mesh);

}  // namespace handsplat::view
