// Camera JSON <-> raster::Camera: {"width", "height", "fx", "fy", "cx", "cy", "world_to_camera": 4x4 rows,
// "near"? (default 0.01)}, validated with errors that name the file and the field.
// Partners: host/io/camera_json.cpp, tests/io/test_camera_json.cpp, docs/formats_render.md.
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

#include "handsplat/raster/camera.hpp"

namespace handsplat::io {

// Largest accepted image side, in pixels (also the CLI's limit).
constexpr int kMaxImageSide = 16384;

// Validates and converts; `source` (a file name or description) opens every error message. Throws
// std::runtime_error for: root not an object, a missing field, a wrong type, width/height not an integer
// in 1..16384, fx/fy <= 0, near <= 0, non-finite numbers, world_to_camera not 4x4, its last row not
// (0, 0, 0, 1), or its rotation block not orthonormal with det +1 (tolerance 1e-3). Unknown fields are ignored.
raster::Camera camera_from_json(const nlohmann::json& j, const std::string& source);
nlohmann::json camera_to_json(const raster::Camera& camera);

// Reads the file (JSON syntax errors name the file and nlohmann's position) and calls camera_from_json.
raster::Camera read_camera_json(const std::filesystem::path& path);
// Writes atomically; doubles are printed round-trip exact, so read_camera_json gives the camera back bit-exact.
void write_camera_json(const std::filesystem::path& path, const raster::Camera& camera);

}  // namespace handsplat::io
