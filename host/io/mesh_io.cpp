// OBJ and PLY triangle-mesh reader and writers (see include/handsplat/io/mesh_io.hpp; the PLY header is
// ply_header.hpp, shared with the Gaussian reader). Polygons are
// fan-triangulated; every index and value is checked so a bad file gives a message, never garbage.
// Tested by tests/io/test_mesh_io.cpp.
#include "handsplat/io/mesh_io.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <vector>

#include "handsplat/io/atomic_file.hpp"
#include "ply_header.hpp"

namespace handsplat::io {
namespace {

std::runtime_error mesh_error(const std::filesystem::path& path, const std::string& msg) {
  return std::runtime_error(fmt::format("{}: {}", path.string(), msg));
}

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

std::vector<char> read_all(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw mesh_error(path, "cannot open mesh file for reading");
  std::vector<char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  return bytes;
}

// Creates the folder first (mesh writers accept a fresh output path), then replaces the file atomically
// so readers never see a partial mesh.
void write_mesh_file(const std::filesystem::path& path, const std::string& bytes) {
  if (path.has_parent_path()) std::filesystem::create_directories(path.parent_path());
  write_file_atomically(path, bytes);
}

struct MeshBuilder {
  std::vector<double> v;  // x y z per vertex
  std::vector<double> c;  // r g b per vertex (may stay empty)
  std::vector<int> f;     // i j k per triangle
  TriMesh finish() const {
    TriMesh m;
    const auto nv = static_cast<Eigen::Index>(v.size() / 3);
    m.vertices = Eigen::Map<const Points3>(v.data(), nv, 3);
    if (!c.empty()) m.colors = Eigen::Map<const Points3>(c.data(), nv, 3);
    m.faces = Eigen::Map<const Faces3>(f.data(), static_cast<Eigen::Index>(f.size() / 3), 3);
    return m;
  }
  // Fan triangulation (0, k, k+1) is exact for the convex polygons meshes store in practice.
  void add_polygon(const std::vector<int>& poly) {
    for (size_t k = 1; k + 1 < poly.size(); ++k) {
      f.push_back(poly[0]);
      f.push_back(poly[k]);
      f.push_back(poly[k + 1]);
    }
  }
};

bool parse_double(const std::string& token, double& out) {
  try {
    size_t used = 0;
    out = std::stod(token, &used);
    return used == token.size();
  } catch (const std::exception&) {
    return false;
  }
}

bool parse_long(const std::string& token, long long& out) {
  try {
    size_t used = 0;
    out = std::stoll(token, &used);
    return used == token.size();
  } catch (const std::exception&) {
    return false;
  }
}

// ---- PLY ----

// Reads scalars from the body, ASCII tokens or binary of either byte order.
class PlyBody {
 public:
  PlyBody(const std::filesystem::path& path, const std::vector<char>& bytes, size_t offset, ply::Format format)
      : path_(path), bytes_(bytes), pos_(offset), format_(format) {}

  double read(ply::Type t, const std::string& what) {
    if (format_ == ply::Format::kAscii) return read_ascii(what);
    const size_t n = static_cast<size_t>(ply::type_bytes(t));
    if (pos_ + n > bytes_.size()) throw mesh_error(path_, fmt::format("file ends inside {}", what));
    unsigned char buf[8];
    std::memcpy(buf, bytes_.data() + pos_, n);
    pos_ += n;
    const bool swap = (format_ == ply::Format::kBinaryLittle) != (std::endian::native == std::endian::little);
    if (swap) std::reverse(buf, buf + n);
    switch (t) {
      case ply::Type::kInt8: {
        int8_t x;
        std::memcpy(&x, buf, 1);
        return x;
      }
      case ply::Type::kUint8: {
        uint8_t x;
        std::memcpy(&x, buf, 1);
        return x;
      }
      case ply::Type::kInt16: {
        int16_t x;
        std::memcpy(&x, buf, 2);
        return x;
      }
      case ply::Type::kUint16: {
        uint16_t x;
        std::memcpy(&x, buf, 2);
        return x;
      }
      case ply::Type::kInt32: {
        int32_t x;
        std::memcpy(&x, buf, 4);
        return x;
      }
      case ply::Type::kUint32: {
        uint32_t x;
        std::memcpy(&x, buf, 4);
        return x;
      }
      case ply::Type::kFloat32: {
        float x;
        std::memcpy(&x, buf, 4);
        return x;
      }
      case ply::Type::kFloat64: {
        double x;
        std::memcpy(&x, buf, 8);
        return x;
      }
    }
    return 0;
  }
  // ASCII PLY requires one element per line; a line is tokenised lazily.
  void begin_row() {
    if (format_ != ply::Format::kAscii) return;
    tokens_.clear();
    next_token_ = 0;
    while (pos_ < bytes_.size()) {
      size_t end = pos_;
      while (end < bytes_.size() && bytes_[end] != '\n') ++end;
      std::string line(bytes_.data() + pos_, end - pos_);
      pos_ = std::min(end + 1, bytes_.size());
      ++line_;
      std::istringstream ss(line);
      std::string tok;
      while (ss >> tok) tokens_.push_back(tok);
      if (!tokens_.empty()) return;
    }
  }
  void set_line(size_t line) { line_ = line; }
  void end_row(const std::string& what) {
    if (format_ == ply::Format::kAscii && next_token_ != tokens_.size())
      throw mesh_error(path_,
                       fmt::format("line {}: {} has {} values, expected {}", line_, what, tokens_.size(), next_token_));
  }

 private:
  double read_ascii(const std::string& what) {
    if (next_token_ >= tokens_.size())
      throw mesh_error(path_, fmt::format("line {}: too few values in {}", line_, what));
    double x = 0;
    if (!parse_double(tokens_[next_token_], x))
      throw mesh_error(path_, fmt::format("line {}: '{}' in {} is not a number", line_, tokens_[next_token_], what));
    ++next_token_;
    return x;
  }

  const std::filesystem::path& path_;
  const std::vector<char>& bytes_;
  size_t pos_;
  ply::Format format_;
  std::vector<std::string> tokens_;
  size_t next_token_ = 0;
  size_t line_ = 0;
};

}  // namespace

void validate_mesh(const TriMesh& mesh, const std::string& what) {
  const auto nv = mesh.vertices.rows();
  if (nv < 3) throw std::runtime_error(fmt::format("{}: mesh has {} vertices, expected at least 3", what, nv));
  if (mesh.faces.rows() < 1) throw std::runtime_error(fmt::format("{}: mesh has no faces, expected at least 1", what));
  for (Eigen::Index i = 0; i < nv; ++i) {
    if (!mesh.vertices.row(i).allFinite())
      throw std::runtime_error(fmt::format("{}: vertex {} is not finite ({}, {}, {})", what, i, mesh.vertices(i, 0),
                                           mesh.vertices(i, 1), mesh.vertices(i, 2)));
  }
  for (Eigen::Index f = 0; f < mesh.faces.rows(); ++f) {
    for (int k = 0; k < 3; ++k) {
      const int id = mesh.faces(f, k);
      if (id < 0 || id >= nv)
        throw std::runtime_error(
            fmt::format("{}: face {} references vertex {}, expected an id in [0, {})", what, f, id, nv));
    }
    if (mesh.faces(f, 0) == mesh.faces(f, 1) || mesh.faces(f, 1) == mesh.faces(f, 2) ||
        mesh.faces(f, 0) == mesh.faces(f, 2))
      throw std::runtime_error(fmt::format("{}: face {} repeats a vertex ({}, {}, {}), expected three distinct ids",
                                           what, f, mesh.faces(f, 0), mesh.faces(f, 1), mesh.faces(f, 2)));
  }
  if (mesh.colors.rows() != 0) {
    if (mesh.colors.rows() != nv)
      throw std::runtime_error(fmt::format("{}: mesh has {} colours for {} vertices, expected one per vertex", what,
                                           mesh.colors.rows(), nv));
    if (!mesh.colors.allFinite()) throw std::runtime_error(fmt::format("{}: a vertex colour is not finite", what));
  }
}

TriMesh read_mesh(const std::filesystem::path& path) {
  const auto ext = lower(path.extension().string());
  if (ext == ".obj") return read_obj(path);
  if (ext == ".ply") return read_ply_mesh(path);
  throw mesh_error(path, fmt::format("unknown mesh extension '{}', expected .obj or .ply", path.extension().string()));
}

TriMesh read_obj(const std::filesystem::path& path) {
  const auto bytes = read_all(path);
  std::istringstream in(std::string(bytes.begin(), bytes.end()));
  MeshBuilder b;
  bool any_color = false, any_plain = false;
  std::string line;
  size_t lineno = 0;
  std::vector<int> poly;
  while (std::getline(in, line)) {
    ++lineno;
    if (auto hash = line.find('#'); hash != std::string::npos) line.resize(hash);
    std::istringstream ss(line);
    std::string tag;
    if (!(ss >> tag)) continue;
    std::vector<std::string> tok;
    for (std::string t; ss >> t;) tok.push_back(t);
    if (tag == "v") {
      // x y z, x y z w (w ignored: exporters write 1), or the common colour extension x y z r g b.
      if (tok.size() != 3 && tok.size() != 4 && tok.size() != 6)
        throw mesh_error(
            path, fmt::format("line {}: 'v' has {} values, expected 3 (x y z) or 6 (x y z r g b)", lineno, tok.size()));
      double x[6] = {0, 0, 0, 0, 0, 0};
      const size_t n = tok.size() == 6 ? 6 : 3;
      for (size_t k = 0; k < tok.size(); ++k) {
        double value = 0;
        if (!parse_double(tok[k], value))
          throw mesh_error(path, fmt::format("line {}: '{}' is not a number", lineno, tok[k]));
        if (k < n) x[k] = value;
      }
      b.v.insert(b.v.end(), {x[0], x[1], x[2]});
      if (n == 6) {
        any_color = true;
        b.c.insert(b.c.end(), {x[3], x[4], x[5]});
      } else {
        any_plain = true;
      }
    } else if (tag == "f") {
      if (tok.size() < 3)
        throw mesh_error(path, fmt::format("line {}: face has {} vertices, expected at least 3", lineno, tok.size()));
      poly.clear();
      const long long nv = static_cast<long long>(b.v.size() / 3);
      for (const auto& t : tok) {
        const std::string first = t.substr(0, t.find('/'));
        long long id = 0;
        if (!parse_long(first, id) || id == 0)
          throw mesh_error(path, fmt::format("line {}: face index '{}' is not a non-zero integer", lineno, t));
        // OBJ indices are 1-based; negative ones count back from the last vertex read so far.
        const long long zero_based = id > 0 ? id - 1 : nv + id;
        if (zero_based < 0 || zero_based >= nv)
          throw mesh_error(
              path, fmt::format("line {}: face index {} out of range, {} vertices defined so far", lineno, id, nv));
        poly.push_back(static_cast<int>(zero_based));
      }
      b.add_polygon(poly);
    }
  }
  if (any_color && any_plain)
    throw mesh_error(path, "some vertices have colours and some do not, expected all or none");
  TriMesh mesh = b.finish();
  validate_mesh(mesh, path.string());
  return mesh;
}

TriMesh read_ply_mesh(const std::filesystem::path& path) {
  ply::Header header;
  {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw mesh_error(path, "cannot open mesh file for reading");
    header = ply::read_header(in, path);
  }
  const auto bytes = read_all(path);
  const std::vector<ply::Element>& elements = header.elements;
  PlyBody body(path, bytes, header.body_offset, header.format);
  body.set_line(header.lines);
  MeshBuilder b;
  bool have_vertex = false, have_face = false;
  for (const auto& e : elements) {
    const bool is_vertex = e.name == "vertex";
    const bool is_face = e.name == "face";
    int ix = -1, iy = -1, iz = -1, ir = -1, ig = -1, ib = -1, iface = -1;
    for (size_t k = 0; k < e.properties.size(); ++k) {
      const auto& n = e.properties[k].name;
      if (n == "x") ix = static_cast<int>(k);
      if (n == "y") iy = static_cast<int>(k);
      if (n == "z") iz = static_cast<int>(k);
      if (n == "red" || n == "r") ir = static_cast<int>(k);
      if (n == "green" || n == "g") ig = static_cast<int>(k);
      if (n == "blue" || n == "b") ib = static_cast<int>(k);
      if ((n == "vertex_indices" || n == "vertex_index") && e.properties[k].is_list) iface = static_cast<int>(k);
    }
    if (is_vertex) {
      if (ix < 0 || iy < 0 || iz < 0) throw mesh_error(path, "element 'vertex' lacks one of the properties x, y, z");
      have_vertex = true;
    }
    if (is_face) {
      if (iface < 0) throw mesh_error(path, "element 'face' has no list property 'vertex_indices'");
      have_face = true;
    }
    const bool colors = is_vertex && ir >= 0 && ig >= 0 && ib >= 0;
    std::vector<int> poly;
    for (uint64_t row = 0; row < e.count; ++row) {
      body.begin_row();
      double xyz[3] = {0, 0, 0}, rgb[3] = {0, 0, 0};
      for (size_t k = 0; k < e.properties.size(); ++k) {
        const auto& p = e.properties[k];
        const std::string what = fmt::format("{} {} property '{}'", e.name, row, p.name);
        if (p.is_list) {
          const double count = body.read(p.count_type, what);
          if (count < 0 || count > 1e6 || count != std::floor(count))
            throw mesh_error(path, fmt::format("{} has list length {}", what, count));
          poly.clear();
          for (int j = 0; j < static_cast<int>(count); ++j) {
            const double id = body.read(p.type, what);
            if (static_cast<int>(k) == iface) {
              if (id != std::floor(id) || id < 0 || id > 2e9)
                throw mesh_error(path, fmt::format("{}: index {} is not a vertex id", what, id));
              poly.push_back(static_cast<int>(id));
            }
          }
          if (is_face && static_cast<int>(k) == iface) {
            if (poly.size() < 3)
              throw mesh_error(path, fmt::format("face {} has {} vertices, expected at least 3", row, poly.size()));
            b.add_polygon(poly);
          }
        } else {
          const double x = body.read(p.type, what);
          const int ki = static_cast<int>(k);
          if (ki == ix) xyz[0] = x;
          if (ki == iy) xyz[1] = x;
          if (ki == iz) xyz[2] = x;
          // Integer colours are 0..255 by convention, float colours 0..1.
          const double cscale = ply::is_float(p.type) ? 1.0 : 1.0 / 255.0;
          if (ki == ir) rgb[0] = x * cscale;
          if (ki == ig) rgb[1] = x * cscale;
          if (ki == ib) rgb[2] = x * cscale;
        }
      }
      body.end_row(fmt::format("{} {}", e.name, row));
      if (is_vertex) {
        b.v.insert(b.v.end(), {xyz[0], xyz[1], xyz[2]});
        if (colors) b.c.insert(b.c.end(), {rgb[0], rgb[1], rgb[2]});
      }
    }
  }
  if (!have_vertex) throw mesh_error(path, "no element 'vertex'");
  if (!have_face) throw mesh_error(path, "no element 'face' (a point cloud, expected a triangle mesh)");
  TriMesh mesh = b.finish();
  validate_mesh(mesh, path.string());
  return mesh;
}

void write_mesh(const std::filesystem::path& path, const TriMesh& mesh) {
  const auto ext = lower(path.extension().string());
  if (ext == ".obj") return write_obj(path, mesh);
  if (ext == ".ply") return write_ply_mesh(path, mesh);
  throw mesh_error(path, fmt::format("unknown mesh extension '{}', expected .obj or .ply", path.extension().string()));
}

void write_obj(const std::filesystem::path& path, const TriMesh& mesh) {
  validate_mesh(mesh, path.string());
  std::string out = "# handsplat mesh\n";
  for (int i = 0; i < mesh.num_vertices(); ++i) {
    out += fmt::format("v {:.9g} {:.9g} {:.9g}", mesh.vertices(i, 0), mesh.vertices(i, 1), mesh.vertices(i, 2));
    if (mesh.has_colors())
      out += fmt::format(" {:.6g} {:.6g} {:.6g}", mesh.colors(i, 0), mesh.colors(i, 1), mesh.colors(i, 2));
    out += '\n';
  }
  for (int f = 0; f < mesh.num_faces(); ++f)
    out += fmt::format("f {} {} {}\n", mesh.faces(f, 0) + 1, mesh.faces(f, 1) + 1, mesh.faces(f, 2) + 1);
  write_mesh_file(path, out);
}

void write_ply_mesh(const std::filesystem::path& path, const TriMesh& mesh, PlyEncoding encoding) {
  validate_mesh(mesh, path.string());
  const bool binary = encoding == PlyEncoding::kBinaryLittleEndian;
  std::string out = fmt::format("ply\nformat {} 1.0\ncomment handsplat mesh\nelement vertex {}\n",
                                binary ? "binary_little_endian" : "ascii", mesh.num_vertices());
  out += "property float x\nproperty float y\nproperty float z\n";
  if (mesh.has_colors()) out += "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  out += fmt::format("element face {}\nproperty list uchar int vertex_indices\nend_header\n", mesh.num_faces());
  auto put = [&out](auto value) {
    static_assert(std::endian::native == std::endian::little, "binary PLY writer assumes a little-endian host");
    char buf[sizeof(value)];
    std::memcpy(buf, &value, sizeof(value));
    out.append(buf, sizeof(value));
  };
  auto to_byte = [](double c) { return static_cast<uint8_t>(std::lround(std::clamp(c, 0.0, 1.0) * 255.0)); };
  for (int i = 0; i < mesh.num_vertices(); ++i) {
    if (binary) {
      for (int k = 0; k < 3; ++k) put(static_cast<float>(mesh.vertices(i, k)));
      if (mesh.has_colors())
        for (int k = 0; k < 3; ++k) put(to_byte(mesh.colors(i, k)));
    } else {
      out += fmt::format("{:.9g} {:.9g} {:.9g}", mesh.vertices(i, 0), mesh.vertices(i, 1), mesh.vertices(i, 2));
      if (mesh.has_colors())
        out += fmt::format(" {} {} {}", to_byte(mesh.colors(i, 0)), to_byte(mesh.colors(i, 1)),
                           to_byte(mesh.colors(i, 2)));
      out += '\n';
    }
  }
  for (int f = 0; f < mesh.num_faces(); ++f) {
    if (binary) {
      put(static_cast<uint8_t>(3));
      for (int k = 0; k < 3; ++k) put(static_cast<int32_t>(mesh.faces(f, k)));
    } else {
      out += fmt::format("3 {} {} {}\n", mesh.faces(f, 0), mesh.faces(f, 1), mesh.faces(f, 2));
    }
  }
  write_mesh_file(path, out);
}

}  // namespace handsplat::io
