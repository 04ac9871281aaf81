// Camera JSON reader/writer with field-by-field validation (pinhole intrinsics + world_to_camera rows).
// Partners: include/handsplat/io/camera_json.hpp, tests/io/test_camera_json.cpp, docs/formats_render.md.
#include "handsplat/io/camera_json.hpp"

#include <fmt/format.h>

#include <Eigen/LU>  // determinant()
#include <cmath>
#include <cstdint>
#include <fstream>
#include <stdexcept>

#include "handsplat/io/atomic_file.hpp"

namespace handsplat::io {
namespace {

namespace fs = std::filesystem;

// A rotation read from a file is rounded to ~7-17 digits; 1e-3 accepts any such rounding and still
// rejects scaled, sheared or mirrored matrices, which would silently distort the render.
constexpr double kOrthonormalTolerance = 1e-3;

std::runtime_error field_error(const std::string& source, const std::string& field, const std::string& what) {
  return std::runtime_error(fmt::format("{}: field '{}' {}", source, field, what));
}

std::string type_of(const nlohmann::json& v) {
  if (v.is_number_integer() || v.is_number_unsigned()) return "an integer";
  if (v.is_number_float()) return "a number";
  const std::string name = v.type_name();
  return (name == "array" || name == "object" ? "an " : "a ") + name;
}

const nlohmann::json& require(const nlohmann::json& j, const std::string& source, const char* field) {
  const auto it = j.find(field);
  if (it == j.end()) throw field_error(source, field, "is missing");
  return *it;
}

double number(const nlohmann::json& v, const std::string& source, const std::string& field) {
  if (!v.is_number()) throw field_error(source, field, fmt::format("is {}, expected a number", type_of(v)));
  const double d = v.get<double>();
  if (!std::isfinite(d)) throw field_error(source, field, fmt::format("is {}, expected a finite number", d));
  return d;
}

int image_side(const nlohmann::json& j, const std::string& source, const char* field) {
  const nlohmann::json& v = require(j, source, field);
  if (!v.is_number()) throw field_error(source, field, fmt::format("is {}, expected an integer", type_of(v)));
  if (v.is_number_unsigned()) {
    const auto u = v.get<uint64_t>();
    if (u < 1 || u > static_cast<uint64_t>(kMaxImageSide)) {
      throw field_error(source, field, fmt::format("is {}, expected an integer in 1..{}", u, kMaxImageSide));
    }
    return static_cast<int>(u);
  }
  if (v.is_number_integer()) {  // signed: parsed negatives, or positives set from C++ ints
    const auto i = v.get<int64_t>();
    if (i < 1 || i > kMaxImageSide) {
      throw field_error(source, field, fmt::format("is {}, expected an integer in 1..{}", i, kMaxImageSide));
    }
    return static_cast<int>(i);
  }
  const double d = v.get<double>();
  // 256.0 is accepted (some writers print every number as float); 256.5 is not.
  if (!std::isfinite(d) || d != std::floor(d)) {
    throw field_error(source, field, fmt::format("is {}, expected an integer", d));
  }
  if (d < 1 || d > kMaxImageSide) {
    throw field_error(source, field, fmt::format("is {}, expected an integer in 1..{}", d, kMaxImageSide));
  }
  return static_cast<int>(d);
}

}  // namespace

raster::Camera camera_from_json(const nlohmann::json& j, const std::string& source) {
  if (!j.is_object()) {
    throw std::runtime_error(
        fmt::format("{}: the root is {}, expected an object with width, height, fx, fy, cx, cy, "
                    "world_to_camera",
                    source, type_of(j)));
  }
  raster::Camera cam;
  cam.width = image_side(j, source, "width");
  cam.height = image_side(j, source, "height");
  cam.fx = number(require(j, source, "fx"), source, "fx");
  cam.fy = number(require(j, source, "fy"), source, "fy");
  cam.cx = number(require(j, source, "cx"), source, "cx");
  cam.cy = number(require(j, source, "cy"), source, "cy");
  if (cam.fx <= 0) throw field_error(source, "fx", fmt::format("is {}, expected > 0", cam.fx));
  if (cam.fy <= 0) throw field_error(source, "fy", fmt::format("is {}, expected > 0", cam.fy));

  const nlohmann::json& m = require(j, source, "world_to_camera");
  if (!m.is_array() || m.size() != 4) {
    throw field_error(source, "world_to_camera",
                      m.is_array() ? fmt::format("has {} rows, expected 4 rows of 4 numbers", m.size())
                                   : fmt::format("is {}, expected 4 rows of 4 numbers", type_of(m)));
  }
  for (int r = 0; r < 4; ++r) {
    const std::string row_name = fmt::format("world_to_camera[{}]", r);
    if (!m[r].is_array() || m[r].size() != 4) {
      throw field_error(source, row_name,
                        m[r].is_array() ? fmt::format("has {} entries, expected 4", m[r].size())
                                        : fmt::format("is {}, expected a row of 4 numbers", type_of(m[r])));
    }
    for (int c = 0; c < 4; ++c) {
      cam.world_to_camera(r, c) = number(m[r][c], source, fmt::format("world_to_camera[{}][{}]", r, c));
    }
  }
  const Eigen::RowVector4d last = cam.world_to_camera.row(3);
  if (last != Eigen::RowVector4d(0, 0, 0, 1)) {
    throw field_error(source, "world_to_camera[3]",
                      fmt::format("is [{}, {}, {}, {}], expected [0, 0, 0, 1] (rows are given, not columns)", last(0),
                                  last(1), last(2), last(3)));
  }
  const Eigen::Matrix3d rot = cam.rotation();
  const double off = (rot.transpose() * rot - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  const double det = rot.determinant();
  if (off > kOrthonormalTolerance || std::abs(det - 1.0) > kOrthonormalTolerance) {
    throw field_error(source, "world_to_camera",
                      fmt::format("has a 3x3 block with max |RᵀR - I| = {:.3g} and det = {:.6g}, expected a rotation "
                                  "(orthonormal, det +1, tolerance {})",
                                  off, det, kOrthonormalTolerance));
  }

  if (const auto it = j.find("near"); it != j.end()) {
    cam.near = number(*it, source, "near");
    if (cam.near <= 0) throw field_error(source, "near", fmt::format("is {}, expected > 0", cam.near));
  }
  return cam;
}

nlohmann::json camera_to_json(const raster::Camera& camera) {
  nlohmann::json j;
  j["width"] = camera.width;
  j["height"] = camera.height;
  j["fx"] = camera.fx;
  j["fy"] = camera.fy;
  j["cx"] = camera.cx;
  j["cy"] = camera.cy;
  nlohmann::json rows = nlohmann::json::array();
  for (int r = 0; r < 4; ++r) {
    nlohmann::json row = nlohmann::json::array();
    for (int c = 0; c < 4; ++c) row.push_back(camera.world_to_camera(r, c));
    rows.push_back(row);
  }
  j["world_to_camera"] = rows;
  j["near"] = camera.near;
  return j;
}

raster::Camera read_camera_json(const fs::path& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(fmt::format("{}: cannot open for reading", path.string()));
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(in);
  } catch (const nlohmann::json::exception& e) {
    throw std::runtime_error(fmt::format("{}: not valid JSON: {}", path.string(), e.what()));
  }
  return camera_from_json(j, path.string());
}

void write_camera_json(const fs::path& path, const raster::Camera& camera) {
  const nlohmann::json j = camera_to_json(camera);
  camera_from_json(j, path.string());  // never write a camera that read_camera_json would reject
  write_file_atomically(path, j.dump(2) + "\n");
}

}  // namespace handsplat::io
