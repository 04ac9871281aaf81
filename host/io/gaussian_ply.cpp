// Standard 3DGS PLY reader/writer, activation (sigmoid/exp/SH gather) and its chain rule back to the
// stored properties. Partners: include/handsplat/io/gaussian_ply.hpp, tests/io/test_gaussian_ply.cpp,
// docs/formats_render.md (the convention), tools/make_sample_scene.py (writes the same layout).
#include "handsplat/io/gaussian_ply.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <bit>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <set>
#include <stdexcept>
#include <string_view>
#include <system_error>

#include "handsplat/io/atomic_file.hpp"
#include "ply_header.hpp"

namespace handsplat::io {
namespace {

namespace fs = std::filesystem;

// Binary bodies are converted in chunks so a multi-GB scene is never held twice.
constexpr size_t kChunkBytes = 8 << 20;

std::runtime_error error(const fs::path& path, const std::string& what) {
  return std::runtime_error(fmt::format("{}: {}", path.string(), what));
}

template <class T>
double load_as_double(const unsigned char* b) {
  T v;
  std::memcpy(&v, b, sizeof v);
  return static_cast<double>(v);
}

// Decodes one binary scalar of type `t` at `p` into double.
double decode(const unsigned char* p, ply::Type type, bool swap) {
  const int t = static_cast<int>(type);  // the loaders below are in ply::Type's order
  unsigned char b[8];
  const int n = ply::type_bytes(type);
  if (swap) {
    for (int k = 0; k < n; ++k) b[k] = p[n - 1 - k];
  } else {
    std::memcpy(b, p, n);
  }
  using Loader = double (*)(const unsigned char*);
  static constexpr Loader kLoaders[] = {load_as_double<int8_t>,   load_as_double<uint8_t>, load_as_double<int16_t>,
                                        load_as_double<uint16_t>, load_as_double<int32_t>, load_as_double<uint32_t>,
                                        load_as_double<float>,    load_as_double<double>};
  return kLoaders[t < 7 ? t : 7](b);
}

// The file's header and which of its elements holds the Gaussians.
struct Header {
  ply::Header file;
  size_t vertex_element = 0;
};

// The shared PLY header, then what a 3DGS file needs of it: a vertex element of distinct scalar
// properties, with nothing stored before it.
Header read_header(std::ifstream& in, const fs::path& path) {
  Header h{ply::read_header(in, path)};
  bool found = false;
  for (size_t e = 0; e < h.file.elements.size() && !found; ++e) {
    if (h.file.elements[e].name == "vertex") {
      h.vertex_element = e;
      found = true;
    }
  }
  if (!found) throw error(path, "no 'element vertex' in the header");
  for (size_t e = 0; e < h.vertex_element; ++e) {
    if (h.file.elements[e].count > 0) {
      throw error(path, fmt::format("element '{}' ({} items) comes before 'vertex'; only elements after 'vertex' are "
                                    "supported (they are ignored)",
                                    h.file.elements[e].name, h.file.elements[e].count));
    }
  }
  std::set<std::string> seen;
  for (const ply::Property& p : h.file.elements[h.vertex_element].properties) {
    if (p.is_list)
      throw error(path, fmt::format("property '{}': list properties are not supported in 'vertex'", p.name));
    if (!seen.insert(p.name).second) throw error(path, fmt::format("property '{}' appears twice", p.name));
  }
  return h;
}

void read_binary_body(std::ifstream& in, const fs::path& path, const Header& h, GaussianPly& ply) {
  const auto& props = h.file.elements[h.vertex_element].properties;
  size_t stride = 0;
  std::vector<size_t> offsets;
  for (const ply::Property& p : props) {
    offsets.push_back(stride);
    stride += ply::type_bytes(p.type);
  }
  std::error_code ec;
  const uintmax_t file_size = fs::file_size(path, ec);
  if (ec) throw error(path, fmt::format("cannot get file size: {}", ec.message()));
  const uint64_t available = file_size > h.file.body_offset ? file_size - h.file.body_offset : 0;
  const uint64_t n = h.file.elements[h.vertex_element].count;
  if (stride == 0 && n > 0) throw error(path, "element 'vertex' has no properties");
  if (stride > 0 && n > available / stride) {
    throw error(path, fmt::format("file too short: {} bytes of vertex data after the header, expected {} vertices x {} "
                                  "bytes = {}",
                                  available, n, stride, static_cast<double>(n) * static_cast<double>(stride)));
  }
  const bool swap = (h.file.format == ply::Format::kBinaryBig) != (std::endian::native == std::endian::big);
  const size_t np = props.size();
  ply.values.resize(n * np);
  const size_t per_chunk = std::max<size_t>(1, kChunkBytes / std::max<size_t>(stride, 1));
  std::vector<unsigned char> buf;
  for (uint64_t start = 0; start < n; start += per_chunk) {
    const size_t rows = static_cast<size_t>(std::min<uint64_t>(per_chunk, n - start));
    buf.resize(rows * stride);
    in.read(reinterpret_cast<char*>(buf.data()), static_cast<std::streamsize>(buf.size()));
    if (static_cast<size_t>(in.gcount()) != buf.size()) {
      throw error(path, fmt::format("read failed at vertex {} of {}", start, n));
    }
    for (size_t r = 0; r < rows; ++r) {
      const unsigned char* row = buf.data() + r * stride;
      float* out = ply.values.data() + (start + r) * np;
      for (size_t p = 0; p < np; ++p) {
        if (props[p].type == ply::Type::kFloat32 && !swap) {
          std::memcpy(&out[p], row + offsets[p], 4);  // the common case stays bit-exact and fast
        } else {
          out[p] = static_cast<float>(decode(row + offsets[p], props[p].type, swap));
        }
      }
    }
  }
}

void read_ascii_body(std::ifstream& in, const fs::path& path, const Header& h, GaussianPly& ply) {
  const size_t np = ply.properties.size();
  const uint64_t n = h.file.elements[h.vertex_element].count;
  // The file size bounds the vertex count (each value takes at least 2 bytes), so a bogus count cannot
  // trigger a huge allocation before the body is read.
  std::error_code ec;
  const uintmax_t file_size = fs::file_size(path, ec);
  if (!ec && np > 0 && n > file_size / (2 * np) + 1) {
    throw error(path,
                fmt::format("file too short: {} bytes cannot hold {} ascii vertices of {} values", file_size, n, np));
  }
  ply.values.resize(n * np);
  std::string line;
  for (uint64_t i = 0; i < n; ++i) {
    if (!std::getline(in, line)) {
      throw error(path, fmt::format("file too short: ascii data ends at vertex {}, expected {} vertices", i, n));
    }
    if (!line.empty() && line.back() == '\r') line.pop_back();
    const auto words = ply::split_words(line);
    if (words.size() < np) {
      throw error(path, fmt::format("vertex {}: {} values on its line, expected {}", i, words.size(), np));
    }
    for (size_t p = 0; p < np; ++p) {
      double v = 0;
      const auto [end, perr] = std::from_chars(words[p].data(), words[p].data() + words[p].size(), v);
      if (perr != std::errc() || end != words[p].data() + words[p].size()) {
        throw error(path,
                    fmt::format("property '{}' of vertex {}: '{}' is not a number", ply.properties[p], i, words[p]));
      }
      ply.values[i * np + p] = static_cast<float>(v);
    }
  }
}

// Finds f_rest_0..f_rest_{M-1} (any order in the file) and returns their columns; throws on gaps.
std::vector<int> rest_columns(const GaussianPly& ply) {
  size_t m = 0;
  for (const std::string& name : ply.properties) {
    if (name.rfind("f_rest_", 0) == 0) ++m;
  }
  std::vector<int> cols(m);
  for (size_t k = 0; k < m; ++k) {
    cols[k] = ply.index_of(fmt::format("f_rest_{}", k));
    if (cols[k] < 0) {
      throw std::runtime_error(
          fmt::format("{}: {} f_rest_* properties but 'f_rest_{}' is missing; expected "
                      "f_rest_0..f_rest_{}",
                      ply.source, m, k, m - 1));
    }
  }
  return cols;
}

int degree_from_rest_count(size_t m, const std::string& source) {
  switch (m) {
    case 0:
      return 0;
    case 9:
      return 1;
    case 24:
      return 2;
    case 45:
      return 3;
    default:
      throw std::runtime_error(
          fmt::format("{}: {} f_rest_* properties, expected 0, 9, 24 or 45 (SH degree 0..3)", source, m));
  }
}

struct Columns {
  int mean[3], dc[3], opacity, scale[3], rot[4];
  std::vector<int> rest;
  int degree;
};

Columns required_columns(const GaussianPly& ply) {
  Columns c{};
  auto need = [&](const std::string& name) {
    const int i = ply.index_of(name);
    if (i < 0) throw std::runtime_error(fmt::format("{}: missing required property '{}'", ply.source, name));
    return i;
  };
  const char* xyz[3] = {"x", "y", "z"};
  for (int k = 0; k < 3; ++k) {
    c.mean[k] = need(xyz[k]);
    c.dc[k] = need(fmt::format("f_dc_{}", k));
    c.scale[k] = need(fmt::format("scale_{}", k));
  }
  c.opacity = need("opacity");
  for (int k = 0; k < 4; ++k) c.rot[k] = need(fmt::format("rot_{}", k));
  c.rest = rest_columns(ply);
  c.degree = degree_from_rest_count(c.rest.size(), ply.source);
  return c;
}

void check_size(const std::string& what, size_t got, size_t want, const std::string& formula) {
  if (got != want) {
    throw std::runtime_error(
        fmt::format("stored_gradients: {} has {} floats, expected {} = {}", what, got, want, formula));
  }
}

}  // namespace

int GaussianPly::index_of(const std::string& name) const {
  for (size_t i = 0; i < properties.size(); ++i) {
    if (properties[i] == name) return static_cast<int>(i);
  }
  return -1;
}

int sh_degree_of(const GaussianPly& ply) { return degree_from_rest_count(rest_columns(ply).size(), ply.source); }

GaussianPly read_gaussian_ply(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw error(path, "cannot open for reading");
  const Header h = read_header(in, path);
  GaussianPly ply;
  ply.source = path.string();
  for (const ply::Property& p : h.file.elements[h.vertex_element].properties) ply.properties.push_back(p.name);
  ply.count = static_cast<size_t>(h.file.elements[h.vertex_element].count);
  if (h.file.format == ply::Format::kAscii) {
    read_ascii_body(in, path, h, ply);
  } else {
    read_binary_body(in, path, h, ply);
  }
  required_columns(ply);  // names missing properties and bad f_rest counts before any value check
  const size_t np = ply.properties.size();
  for (size_t i = 0; i < ply.count; ++i) {
    for (size_t p = 0; p < np; ++p) {
      const float v = ply.values[i * np + p];
      if (!std::isfinite(v)) {
        throw error(path,
                    fmt::format("property '{}' of vertex {} is {}, expected a finite number", ply.properties[p], i, v));
      }
    }
  }
  return ply;
}

void write_gaussian_ply(const fs::path& path, const GaussianPly& ply) {
  const size_t np = ply.properties.size();
  if (np == 0) throw error(path, "cannot write a PLY with no properties");
  if (ply.values.size() != ply.count * np) {
    throw error(path, fmt::format("values has {} floats, expected count * properties = {} * {} = {}", ply.values.size(),
                                  ply.count, np, ply.count * np));
  }
  std::set<std::string> seen;
  for (const std::string& name : ply.properties) {
    if (name.empty() || name.find_first_of(" \t\r\n") != std::string::npos) {
      throw error(path, fmt::format("property name '{}' is empty or contains whitespace", name));
    }
    if (!seen.insert(name).second) throw error(path, fmt::format("property '{}' appears twice", name));
  }
  for (size_t i = 0; i < ply.count; ++i) {
    for (size_t p = 0; p < np; ++p) {
      if (!std::isfinite(ply.values[i * np + p])) {
        throw error(path, fmt::format("property '{}' of vertex {} is {}, refusing to write a non-finite value",
                                      ply.properties[p], i, ply.values[i * np + p]));
      }
    }
  }
  std::string header = fmt::format("ply\nformat binary_little_endian 1.0\nelement vertex {}\n", ply.count);
  for (const std::string& name : ply.properties) header += fmt::format("property float {}\n", name);
  header += "end_header\n";

  // Streamed from ply.values rather than through write_file_atomically, so a multi-GB scene is never held twice.
  write_atomically(path, [&](const fs::path& tmp) {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw error(path, fmt::format("cannot open temporary file {} for writing", tmp.string()));
    out.write(header.data(), static_cast<std::streamsize>(header.size()));
    if constexpr (std::endian::native == std::endian::little) {
      out.write(reinterpret_cast<const char*>(ply.values.data()),
                static_cast<std::streamsize>(ply.values.size() * sizeof(float)));
    } else {
      for (float v : ply.values) {
        const uint32_t u = std::bit_cast<uint32_t>(v);
        const char le[4] = {static_cast<char>(u), static_cast<char>(u >> 8), static_cast<char>(u >> 16),
                            static_cast<char>(u >> 24)};
        out.write(le, 4);
      }
    }
    out.close();
    if (!out) throw error(path, "write failed (disk full?)");
  });
}

raster::Gaussians activate(const GaussianPly& ply) {
  const Columns c = required_columns(ply);
  const size_t n = ply.count;
  const size_t np = ply.properties.size();
  if (ply.values.size() != n * np) {
    throw std::runtime_error(fmt::format("{}: values has {} floats, expected count * properties = {}", ply.source,
                                         ply.values.size(), n * np));
  }
  raster::Gaussians g;
  g.color_mode = raster::ColorMode::sh(c.degree);
  g.resize(n);
  const int coeffs = g.color_mode.sh_coeffs();
  const size_t rest_per_channel = static_cast<size_t>(coeffs - 1);
  for (size_t i = 0; i < n; ++i) {
    for (int k = 0; k < 3; ++k) {
      g.means[i * 3 + k] = ply.at(i, c.mean[k]);
      const double s = std::exp(static_cast<double>(ply.at(i, c.scale[k])));
      if (!std::isfinite(static_cast<float>(s))) {
        throw std::runtime_error(fmt::format("{}: property 'scale_{}' of vertex {} is {}; exp() of it overflows float",
                                             ply.source, k, i, ply.at(i, c.scale[k])));
      }
      g.scales[i * 3 + k] = static_cast<float>(s);
    }
    for (int k = 0; k < 4; ++k) g.quats[i * 4 + k] = ply.at(i, c.rot[k]);
    g.opacities[i] = static_cast<float>(1.0 / (1.0 + std::exp(-static_cast<double>(ply.at(i, c.opacity)))));
    float* col = g.colors.data() + i * static_cast<size_t>(coeffs) * 3;
    for (int ch = 0; ch < 3; ++ch) {
      col[ch] = ply.at(i, c.dc[ch]);
      for (size_t k = 0; k < rest_per_channel; ++k) {
        col[(k + 1) * 3 + ch] = ply.at(i, c.rest[ch * rest_per_channel + k]);
      }
    }
  }
  return g;
}

GaussianPly deactivate(const raster::Gaussians& g) {
  if (g.color_mode.kind != raster::ColorKind::kSh) {
    throw std::runtime_error("deactivate: Gaussians have feature colours; the 3DGS PLY stores SH only");
  }
  if (g.color_mode.sh_degree < 0 || g.color_mode.sh_degree > 3) {
    throw std::runtime_error(fmt::format("deactivate: SH degree {}, expected 0..3", g.color_mode.sh_degree));
  }
  const size_t n = g.size();
  const int coeffs = g.color_mode.sh_coeffs();
  const size_t rest_per_channel = static_cast<size_t>(coeffs - 1);
  auto need = [&](const char* field, size_t got, size_t want) {
    if (got != want) {
      throw std::runtime_error(
          fmt::format("deactivate: {} has {} floats, expected {} for {} Gaussians", field, got, want, n));
    }
  };
  need("means", g.means.size(), n * 3);
  need("quats", g.quats.size(), n * 4);
  need("scales", g.scales.size(), n * 3);
  need("colors", g.colors.size(), n * coeffs * 3);

  GaussianPly ply;
  ply.source = "deactivate()";
  ply.count = n;
  ply.properties = {"x", "y", "z", "nx", "ny", "nz", "f_dc_0", "f_dc_1", "f_dc_2"};
  for (size_t k = 0; k < 3 * rest_per_channel; ++k) ply.properties.push_back(fmt::format("f_rest_{}", k));
  for (const char* name : {"opacity", "scale_0", "scale_1", "scale_2", "rot_0", "rot_1", "rot_2", "rot_3"}) {
    ply.properties.emplace_back(name);
  }
  const size_t np = ply.properties.size();
  ply.values.assign(n * np, 0.0f);
  for (size_t i = 0; i < n; ++i) {
    float* row = ply.values.data() + i * np;
    for (int k = 0; k < 3; ++k) row[k] = g.means[i * 3 + k];
    const float* col = g.colors.data() + i * static_cast<size_t>(coeffs) * 3;
    for (int ch = 0; ch < 3; ++ch) {
      row[6 + ch] = col[ch];
      for (size_t k = 0; k < rest_per_channel; ++k) row[9 + ch * rest_per_channel + k] = col[(k + 1) * 3 + ch];
    }
    size_t p = 9 + 3 * rest_per_channel;
    const double o = g.opacities[i];
    if (!(o > 0.0 && o < 1.0)) {
      throw std::runtime_error(fmt::format("deactivate: opacities[{}] = {}, expected a value in (0, 1)", i, o));
    }
    row[p++] = static_cast<float>(std::log(o / (1.0 - o)));
    for (int k = 0; k < 3; ++k) {
      const double s = g.scales[i * 3 + k];
      if (!(s > 0.0) || !std::isfinite(s)) {
        throw std::runtime_error(fmt::format("deactivate: scales[{}] = {}, expected a finite value > 0", i * 3 + k, s));
      }
      row[p++] = static_cast<float>(std::log(s));
    }
    for (int k = 0; k < 4; ++k) row[p++] = g.quats[i * 4 + k];
  }
  return ply;
}

GaussianPly stored_gradients(const GaussianPly& scene, const raster::Gaussians& activated,
                             const raster::GaussianGrads& grads) {
  const Columns c = required_columns(scene);
  const size_t n = scene.count;
  if (activated.color_mode.kind != raster::ColorKind::kSh || activated.color_mode.sh_degree != c.degree) {
    throw std::runtime_error(
        fmt::format("stored_gradients: activated Gaussians must have SH degree {} as {} has", c.degree, scene.source));
  }
  const size_t coeffs = static_cast<size_t>(activated.color_mode.sh_coeffs());
  check_size("activated.opacities", activated.opacities.size(), n, "n");
  check_size("activated.scales", activated.scales.size(), n * 3, "n*3");
  check_size("grads.means", grads.means.size(), n * 3, "n*3");
  check_size("grads.quats", grads.quats.size(), n * 4, "n*4");
  check_size("grads.scales", grads.scales.size(), n * 3, "n*3");
  check_size("grads.opacities", grads.opacities.size(), n, "n");
  check_size("grads.colors", grads.colors.size(), n * coeffs * 3, "n*coeffs*3");

  GaussianPly out;
  out.properties = scene.properties;
  out.count = n;
  out.source = scene.source + " (gradients)";
  const size_t np = scene.properties.size();
  out.values.assign(n * np, 0.0f);
  const size_t rest_per_channel = coeffs - 1;
  for (size_t i = 0; i < n; ++i) {
    float* row = out.values.data() + i * np;
    const float* v_col = grads.colors.data() + i * coeffs * 3;
    for (int k = 0; k < 3; ++k) {
      row[c.mean[k]] = grads.means[i * 3 + k];
      // s = exp(l)  =>  dL/dl = dL/ds * s
      row[c.scale[k]] = static_cast<float>(static_cast<double>(grads.scales[i * 3 + k]) * activated.scales[i * 3 + k]);
      row[c.dc[k]] = v_col[k];
      for (size_t r = 0; r < rest_per_channel; ++r) row[c.rest[k * rest_per_channel + r]] = v_col[(r + 1) * 3 + k];
    }
    // o = sigmoid(x)  =>  do/dx = o (1 - o)
    const double o = activated.opacities[i];
    row[c.opacity] = static_cast<float>(static_cast<double>(grads.opacities[i]) * o * (1.0 - o));
    for (int k = 0; k < 4; ++k) row[c.rot[k]] = grads.quats[i * 4 + k];
  }
  return out;
}

}  // namespace handsplat::io
