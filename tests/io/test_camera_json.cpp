// Tests for the camera JSON reader/writer (host/io/camera_json.cpp): bit-exact round trip, the optional
// near, accepted number spellings, and every validation error naming the file and the field.
#include <gtest/gtest.h>
#include <unistd.h>

#include <bit>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "handsplat/io/camera_json.hpp"
#include "support/temp_dir.hpp"

namespace handsplat::io {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

class CameraJsonTest : public ::testing::Test {
 protected:
  void SetUp() override {
    tmp_.emplace(handsplat::test::TempDir::for_current_test("cam"));
    dir_ = tmp_->path();
  }

  fs::path write_text(const std::string& name, const std::string& text) const {
    std::ofstream(dir_ / name) << text;
    return dir_ / name;
  }

  // Writes `j` as cam.json, expects read_camera_json to throw, and checks the message names the file and `parts`.
  void expect_error(const json& j, const std::vector<std::string>& parts) { expect_text_error(j.dump(), parts); }
  void expect_text_error(const std::string& text, const std::vector<std::string>& parts) {
    const fs::path p = write_text("cam.json", text);
    try {
      read_camera_json(p);
      ADD_FAILURE() << "no error for " << text;
    } catch (const std::runtime_error& e) {
      const std::string msg = e.what();
      EXPECT_NE(msg.find("cam.json"), std::string::npos) << msg;
      for (const auto& part : parts) EXPECT_NE(msg.find(part), std::string::npos) << "'" << part << "' not in: " << msg;
    }
  }

  // camera_from_json on an in-memory value, with "mem" as the source.
  static void expect_message(const json& j, const std::vector<std::string>& parts) {
    try {
      camera_from_json(j, "mem");
      ADD_FAILURE() << "no error for " << j.dump();
    } catch (const std::runtime_error& e) {
      const std::string msg = e.what();
      EXPECT_EQ(msg.rfind("mem: ", 0), 0u) << msg;
      for (const auto& part : parts) EXPECT_NE(msg.find(part), std::string::npos) << "'" << part << "' not in: " << msg;
    }
  }

  std::optional<handsplat::test::TempDir> tmp_;  // removed with the fixture
  fs::path dir_;
};

// A valid camera: 30 degrees about y, translated.
json good() {
  const double c = std::cos(0.5236), s = std::sin(0.5236);
  return json{{"width", 320},
              {"height", 240},
              {"fx", 277.1281292110204},
              {"fy", 277.1281292110204},
              {"cx", 160.0},
              {"cy", 120.0},
              {"world_to_camera", {{c, 0, s, 0.1}, {0, 1, 0, -0.2}, {-s, 0, c, 4.0}, {0, 0, 0, 1}}}};
}

TEST_F(CameraJsonTest, ReadsFieldsAndDefaultsNear) {
  const raster::Camera cam = read_camera_json(write_text("cam.json", good().dump(2)));
  EXPECT_EQ(cam.width, 320);
  EXPECT_EQ(cam.height, 240);
  EXPECT_EQ(cam.fx, 277.1281292110204);
  EXPECT_EQ(cam.cx, 160.0);
  EXPECT_EQ(cam.cy, 120.0);
  EXPECT_EQ(cam.near, 0.01);
  EXPECT_EQ(cam.world_to_camera(0, 3), 0.1);  // rows, not columns
  EXPECT_EQ(cam.world_to_camera(2, 3), 4.0);
  EXPECT_EQ(cam.world_to_camera(2, 0), -std::sin(0.5236));
  json j = good();
  j["near"] = 0.25;
  j["name"] = "unknown fields are ignored";
  j["width"] = 64.0;  // integral floats are integers
  const raster::Camera cam2 = read_camera_json(write_text("cam2.json", j.dump()));
  EXPECT_EQ(cam2.near, 0.25);
  EXPECT_EQ(cam2.width, 64);
}

TEST_F(CameraJsonTest, RoundTripIsBitExact) {
  raster::Camera cam;
  cam.width = 7;
  cam.height = 16384;
  cam.fx = 1.0 / 3.0;
  cam.fy = 1e-300;
  cam.cx = -0.1;
  cam.cy = 3.141592653589793;
  cam.near = 0.123456789012345678;
  const double a = 0.7;
  cam.world_to_camera << std::cos(a), -std::sin(a), 0, 1.0 / 7.0,  //
      std::sin(a), std::cos(a), 0, -2e-17,                         //
      0, 0, 1, 12345.678901234567,                                 //
      0, 0, 0, 1;
  const fs::path p = dir_ / "rt.json";
  write_camera_json(p, cam);
  const raster::Camera back = read_camera_json(p);
  EXPECT_EQ(back.width, cam.width);
  EXPECT_EQ(back.height, cam.height);
  for (auto [x, y] :
       {std::pair{back.fx, cam.fx}, {back.fy, cam.fy}, {back.cx, cam.cx}, {back.cy, cam.cy}, {back.near, cam.near}}) {
    EXPECT_EQ(std::bit_cast<uint64_t>(x), std::bit_cast<uint64_t>(y)) << x << " vs " << y;
  }
  for (int i = 0; i < 16; ++i) {
    EXPECT_EQ(std::bit_cast<uint64_t>(back.world_to_camera(i / 4, i % 4)),
              std::bit_cast<uint64_t>(cam.world_to_camera(i / 4, i % 4)))
        << "entry " << i;
  }
  size_t entries = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir_)) ++entries;
  EXPECT_EQ(entries, 1u) << "a temporary file was left behind";
}

TEST_F(CameraJsonTest, WriterRefusesAnInvalidCamera) {
  raster::Camera cam;  // width 0
  cam.fx = cam.fy = 1;
  try {
    write_camera_json(dir_ / "bad.json", cam);
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("bad.json: field 'width'"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(dir_ / "bad.json"));
}

TEST_F(CameraJsonTest, MissingFieldsAreNamed) {
  for (const char* field : {"width", "height", "fx", "fy", "cx", "cy", "world_to_camera"}) {
    json j = good();
    j.erase(field);
    expect_error(j, {std::string("field '") + field + "' is missing"});
  }
}

TEST_F(CameraJsonTest, WrongTypesAreNamed) {
  json j = good();
  j["fx"] = "277";
  expect_error(j, {"field 'fx'", "a string", "expected a number"});
  j = good();
  j["width"] = true;
  expect_error(j, {"field 'width'", "boolean", "expected an integer"});
  j = good();
  j["near"] = nullptr;
  expect_error(j, {"field 'near'", "null"});
  j = good();
  j["world_to_camera"] = 5;
  expect_error(j, {"field 'world_to_camera'", "4 rows of 4"});
  j = good();
  j["world_to_camera"][1][2] = "0";
  expect_error(j, {"field 'world_to_camera[1][2]'", "expected a number"});
  expect_text_error("[1, 2, 3]", {"root is an array", "expected an object"});
}

TEST_F(CameraJsonTest, ImageSizeLimits) {
  for (const json& bad : {json(0), json(-5), json(16385), json(1e12), json(256.5), json(18446744073709551615ull)}) {
    json j = good();
    j["height"] = bad;
    expect_error(j, {"field 'height'", "expected an integer"});
  }
  json j = good();
  j["width"] = 16384;
  j["height"] = 1;
  const raster::Camera cam = read_camera_json(write_text("edge.json", j.dump()));
  EXPECT_EQ(cam.width, 16384);
  EXPECT_EQ(cam.height, 1);
}

TEST_F(CameraJsonTest, IntrinsicsAndNearMustBePositiveAndFinite) {
  for (const char* field : {"fx", "fy"}) {
    for (double bad : {0.0, -1.0}) {
      json j = good();
      j[field] = bad;
      expect_error(j, {std::string("field '") + field + "'", "expected > 0"});
    }
  }
  json j = good();
  j["near"] = 0.0;
  expect_error(j, {"field 'near'", "expected > 0"});
  // JSON text has no NaN, and nlohmann rejects an overflowing literal at parse time (still naming the file).
  expect_text_error(
      R"({"width": 4, "height": 4, "fx": 1, "fy": 1, "cx": 1e999, "cy": 0,
          "world_to_camera": [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]})",
      {"not valid JSON", "1e999"});
  // Non-finite numbers can still arrive through camera_from_json from a JSON built in memory.
  for (const char* field : {"fx", "cy", "near"}) {
    json j = good();
    j[field] = std::numeric_limits<double>::quiet_NaN();
    expect_message(j, {std::string("field '") + field + "'", "expected a finite number"});
  }
  j = good();
  j["world_to_camera"][1][3] = -std::numeric_limits<double>::infinity();
  expect_message(j, {"field 'world_to_camera[1][3]'", "-inf", "finite"});
}

TEST_F(CameraJsonTest, WorldToCameraShape) {
  json j = good();
  j["world_to_camera"].erase(3);
  expect_error(j, {"field 'world_to_camera'", "has 3 rows"});
  j = good();
  j["world_to_camera"][2].erase(0);
  expect_error(j, {"field 'world_to_camera[2]'", "has 3 entries", "expected 4"});
  j = good();
  j["world_to_camera"][3] = {0, 0, 1, 1};
  expect_error(j, {"field 'world_to_camera[3]'", "expected [0, 0, 0, 1]"});
  // A transposed (column-major) matrix puts the translation in the last row.
  j = good();
  json t = json::array();
  for (int c = 0; c < 4; ++c)
    t.push_back({j["world_to_camera"][0][c], j["world_to_camera"][1][c], j["world_to_camera"][2][c],
                 j["world_to_camera"][3][c]});
  j["world_to_camera"] = t;
  expect_error(j, {"field 'world_to_camera[3]'", "rows are given"});
  j = good();
  j["world_to_camera"][0][0] = 2.0;  // a scale, not a rotation
  expect_error(j, {"field 'world_to_camera'", "expected a rotation"});
  j = good();
  j["world_to_camera"][0] = {-1, 0, 0, 0};  // mirrored
  j["world_to_camera"][1] = {0, 1, 0, 0};
  j["world_to_camera"][2] = {0, 0, 1, 0};
  expect_error(j, {"field 'world_to_camera'", "det = -1"});
}

TEST_F(CameraJsonTest, SyntaxErrorsAndMissingFiles) {
  expect_text_error("{\"width\": 3,", {"not valid JSON"});
  expect_text_error("", {"not valid JSON"});
  try {
    read_camera_json(dir_ / "nope.json");
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("nope.json: cannot open"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace handsplat::io
