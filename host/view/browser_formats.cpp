// encode_splat and encode_mesh: the byte layouts of include/handsplat/view/browser_formats.hpp, written
// field by field in little-endian order (the page reads them with DataView / typed arrays on x86 and
// ARM alike). Partners: docs/viewer.md, viewer/app/viewer.js.
#include "handsplat/view/browser_formats.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <stdexcept>

namespace handsplat::view {

namespace {

static_assert(std::endian::native == std::endian::little, "the formats are written as the host stores them");

template <typename T>
void put(std::string& out, T value) {
  char bytes[sizeof(T)];
  std::memcpy(bytes, &value, sizeof(T));
  out.append(bytes, sizeof(T));
}

uint8_t unit_byte(float v) { return static_cast<uint8_t>(std::lround(std::clamp(v, 0.f, 1.f) * 255.f)); }

}  // namespace

std::string encode_splat(const raster::Gaussians& g) {
  if (g.color_mode.kind != raster::ColorKind::kFeatures || g.color_mode.channels != 3)
    throw std::invalid_argument(fmt::format("encode_splat: colours are {} with {} channels, expected RGB features",
                                            g.color_mode.kind == raster::ColorKind::kSh ? "SH" : "features",
                                            g.color_mode.output_channels()));
  const size_t n = g.size();
  if (g.means.size() != n * 3 || g.quats.size() != n * 4 || g.scales.size() != n * 3 || g.colors.size() != n * 3)
    throw std::invalid_argument(fmt::format("encode_splat: field sizes do not match {} Gaussians", n));
  std::string out;
  out.reserve(n * kSplatRecordBytes);
  for (size_t i = 0; i < n; ++i) {
    const float* q = &g.quats[i * 4];
    const float norm = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    bool finite = std::isfinite(norm) && std::isfinite(g.opacities[i]);
    for (int c = 0; c < 3; ++c)
      finite = finite && std::isfinite(g.means[i * 3 + c]) && std::isfinite(g.scales[i * 3 + c]) &&
               std::isfinite(g.colors[i * 3 + c]);
    if (!finite) throw std::invalid_argument(fmt::format("encode_splat: Gaussian {} has a non-finite field", i));
    if (norm == 0.f) throw std::invalid_argument(fmt::format("encode_splat: Gaussian {} has a zero quaternion", i));
    for (int c = 0; c < 3; ++c) put(out, g.means[i * 3 + c]);
    for (int c = 0; c < 3; ++c) put(out, g.scales[i * 3 + c]);
    for (int c = 0; c < 3; ++c) put(out, unit_byte(g.colors[i * 3 + c]));
    put(out, unit_byte(g.opacities[i]));
    for (int c = 0; c < 4; ++c)
      put(out, static_cast<uint8_t>(std::clamp(std::lround(q[c] / norm * 128.f + 128.f), 0L, 255L)));
  }
  return out;
}

std::string encode_mesh(const io::TriMesh& mesh) {
  io::validate_mesh(mesh, "encode_mesh");
  const auto V = static_cast<uint32_t>(mesh.num_vertices()), F = static_cast<uint32_t>(mesh.num_faces());
  std::string out;
  out.reserve(12 + 12 * (size_t{V} + F));
  put(out, kMeshMagic);
  put(out, V);
  put(out, F);
  for (uint32_t v = 0; v < V; ++v)
    for (int c = 0; c < 3; ++c) put(out, static_cast<float>(mesh.vertices(v, c)));
  for (uint32_t f = 0; f < F; ++f)
    for (int c = 0; c < 3; ++c) put(out, static_cast<uint32_t>(mesh.faces(f, c)));
  return out;
}

}  // namespace handsplat::view
