// encode_splat and encode_mesh (host/view/browser_formats.cpp): every byte where docs/viewer.md puts it,
// the quantisation of colour, opacity and rotation, and the inputs refused.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>

#include "handsplat/view/browser_formats.hpp"

namespace handsplat::view {
namespace {

template <typename T>
T read_at(const std::string& bytes, size_t offset) {
  T v;
  std::memcpy(&v, bytes.data() + offset, sizeof(T));
  return v;
}

raster::Gaussians two_gaussians() {
  raster::Gaussians g;
  g.color_mode = raster::ColorMode::features(3);
  g.resize(2);
  g.means = {0.1f, -0.2f, 0.5f, 1.f, 2.f, 3.f};
  g.scales = {0.01f, 0.02f, 0.03f, 1e-4f, 2e-4f, 3e-4f};
  g.quats = {2.f, 0.f, 0.f, 0.f, 0.5f, -0.5f, 0.5f, -0.5f};  // unnormalised first, unit second
  g.opacities = {0.5f, 0.999f};
  g.colors = {0.f, 1.f, 0.2f, -0.3f, 1.7f, 0.5f};  // out of [0, 1] values clamp
  return g;
}

TEST(BrowserFormats, SplatRecordsHoldEveryFieldWhereDocumented) {
  const std::string b = encode_splat(two_gaussians());
  ASSERT_EQ(b.size(), 2 * kSplatRecordBytes);
  EXPECT_FLOAT_EQ(read_at<float>(b, 0), 0.1f);
  EXPECT_FLOAT_EQ(read_at<float>(b, 4), -0.2f);
  EXPECT_FLOAT_EQ(read_at<float>(b, 8), 0.5f);
  EXPECT_FLOAT_EQ(read_at<float>(b, 12), 0.01f);
  EXPECT_FLOAT_EQ(read_at<float>(b, 20), 0.03f);
  EXPECT_EQ(read_at<uint8_t>(b, 24), 0);
  EXPECT_EQ(read_at<uint8_t>(b, 25), 255);
  EXPECT_EQ(read_at<uint8_t>(b, 26), 51);   // round(0.2 * 255)
  EXPECT_EQ(read_at<uint8_t>(b, 27), 128);  // round(0.5 * 255)
  // (2, 0, 0, 0) normalised to (1, 0, 0, 0): w = 128 + 128 clamps to 255.
  EXPECT_EQ(read_at<uint8_t>(b, 28), 255);
  EXPECT_EQ(read_at<uint8_t>(b, 29), 128);
  const size_t o = kSplatRecordBytes;
  EXPECT_FLOAT_EQ(read_at<float>(b, o + 8), 3.f);
  EXPECT_FLOAT_EQ(read_at<float>(b, o + 16), 2e-4f);
  EXPECT_EQ(read_at<uint8_t>(b, o + 24), 0);    // -0.3 clamps to 0
  EXPECT_EQ(read_at<uint8_t>(b, o + 25), 255);  // 1.7 clamps to 1
  EXPECT_EQ(read_at<uint8_t>(b, o + 27), 255);  // round(0.999 * 255)
  EXPECT_EQ(read_at<uint8_t>(b, o + 28), 192);  // 0.5 * 128 + 128
  EXPECT_EQ(read_at<uint8_t>(b, o + 29), 64);   // -0.5 * 128 + 128
  EXPECT_EQ(read_at<uint8_t>(b, o + 30), 192);
  EXPECT_EQ(read_at<uint8_t>(b, o + 31), 64);
}

TEST(BrowserFormats, SplatOfNoGaussiansIsEmpty) {
  raster::Gaussians g;
  g.color_mode = raster::ColorMode::features(3);
  EXPECT_TRUE(encode_splat(g).empty());
}

TEST(BrowserFormats, SplatRefusesOtherColoursZeroRotationsAndNonFiniteFields) {
  raster::Gaussians sh = two_gaussians();
  sh.color_mode = raster::ColorMode::sh(0);
  EXPECT_THROW(encode_splat(sh), std::invalid_argument);
  raster::Gaussians zero = two_gaussians();
  std::fill(zero.quats.begin() + 4, zero.quats.end(), 0.f);
  try {
    encode_splat(zero);
    FAIL() << "a zero quaternion was encoded";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("Gaussian 1 has a zero quaternion"), std::string::npos) << e.what();
  }
  raster::Gaussians nan = two_gaussians();
  nan.means[4] = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THROW(encode_splat(nan), std::invalid_argument);
  raster::Gaussians short_colours = two_gaussians();
  short_colours.colors.pop_back();
  EXPECT_THROW(encode_splat(short_colours), std::invalid_argument);
}

TEST(BrowserFormats, MeshMessageHoldsHeaderVerticesAndFaces) {
  io::TriMesh m;
  m.vertices.resize(4, 3);
  m.vertices << 0, 0, 0.5, 1, 0, 0.5, 0, 1, 0.5, 0.25, 0.25, 0.75;
  m.faces.resize(2, 3);
  m.faces << 0, 1, 2, 0, 2, 3;
  const std::string b = encode_mesh(m);
  ASSERT_EQ(b.size(), 12u + 4 * 12 + 2 * 12);
  EXPECT_EQ(read_at<uint32_t>(b, 0), kMeshMagic);
  EXPECT_EQ(std::string(b.data(), 4), "HSM1");
  EXPECT_EQ(read_at<uint32_t>(b, 4), 4u);
  EXPECT_EQ(read_at<uint32_t>(b, 8), 2u);
  EXPECT_FLOAT_EQ(read_at<float>(b, 12 + 3 * 12 + 8), 0.75f);
  EXPECT_EQ(read_at<uint32_t>(b, 12 + 48 + 12 + 8), 3u);
}

TEST(BrowserFormats, MeshRefusesAnInvalidMesh) {
  io::TriMesh m;
  m.vertices.resize(3, 3);
  m.vertices.setZero();
  m.faces.resize(1, 3);
  m.faces << 0, 1, 5;
  EXPECT_THROW(encode_mesh(m), std::runtime_error);
}

}  // namespace
}  // namespace handsplat::view
