// Tests for the image files (host/io/exr_image.cpp and host/io/png_image.cpp): EXR round trips with the
// renderer's five channels at a non-square size, half/offset files written with Imf directly, the RGB
// weights reader and its errors, the PNG writer's clamping, rounding and channel order, and its bytes against
// cv::imencode's (the program encodes with libpng itself so it need not map OpenCV's imgcodecs; docs/startup.md).
#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfOutputFile.h>
#include <gtest/gtest.h>
#include <half.h>
#include <unistd.h>

#include <bit>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <limits>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "handsplat/io/exr_image.hpp"
#include "handsplat/io/image_codec.hpp"
#include "handsplat/io/png_image.hpp"
#include "support/error_of.hpp"
#include "support/random_data.hpp"
#include "support/temp_dir.hpp"

namespace handsplat::io {
namespace {

using handsplat::test::error_of;

namespace fs = std::filesystem;

class ImageFileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    tmp_.emplace(handsplat::test::TempDir::for_current_test("img"));
    dir_ = tmp_->path();
  }

  size_t entries() const {
    size_t n = 0;
    for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir_)) ++n;
    return n;
  }

  std::optional<handsplat::test::TempDir> tmp_;  // removed with the fixture
  fs::path dir_;
};

std::vector<float> random_plane(size_t n, unsigned seed) {
  std::mt19937 rng(seed);
  return test::normal_vector<float>(rng, n, 3.0f);
}

void expect_contains(const std::string& msg, const std::vector<std::string>& parts) {
  for (const auto& part : parts) EXPECT_NE(msg.find(part), std::string::npos) << "'" << part << "' not in: " << msg;
}

TEST_F(ImageFileTest, ExrRoundTripFiveChannelsNonSquareIsBitExact) {
  constexpr int kW = 7, kH = 5;
  const char* names[] = {"R", "G", "B", "A", "Z"};
  std::vector<std::vector<float>> planes;
  for (int c = 0; c < 5; ++c) planes.push_back(random_plane(kW * kH, 10 + c));
  planes[0][0] = -0.0f;
  planes[1][1] = std::numeric_limits<float>::denorm_min();
  planes[4][kW * kH - 1] = std::numeric_limits<float>::max();
  planes[3][kW] = 65504.0f * 4;  // beyond half range: must not be stored as half
  std::vector<ExrChannel> channels;
  for (int c = 0; c < 5; ++c) channels.push_back({names[c], planes[c].data()});
  const fs::path p = dir_ / "render.exr";
  write_exr(p, kW, kH, channels);
  EXPECT_EQ(entries(), 1u) << "a temporary file was left behind";

  const ExrImage img = read_exr(p);
  EXPECT_EQ(img.width, kW);
  EXPECT_EQ(img.height, kH);
  EXPECT_EQ(img.channels.size(), 5u);
  for (int c = 0; c < 5; ++c) {
    const std::vector<float>& got = img.channel(names[c]);
    ASSERT_EQ(got.size(), static_cast<size_t>(kW * kH)) << names[c];
    for (int i = 0; i < kW * kH; ++i) {
      ASSERT_EQ(std::bit_cast<uint32_t>(got[i]), std::bit_cast<uint32_t>(planes[c][i]))
          << "channel " << names[c] << " pixel " << i << ": " << got[i] << " vs " << planes[c][i];
    }
  }
  expect_contains(error_of([&] { img.channel("Y"); }), {"render.exr", "no channel 'Y'", "A, B, G, R, Z"});

  // Overwriting replaces atomically; one pixel and one channel work.
  const float one = 0.25f;
  write_exr(p, 1, 1, {{"Y", &one}});
  const ExrImage small = read_exr(p);
  EXPECT_EQ(small.width, 1);
  EXPECT_EQ(small.channel("Y"), std::vector<float>{0.25f});
  EXPECT_FALSE(small.has("R"));
  EXPECT_EQ(entries(), 1u);
}

TEST_F(ImageFileTest, ExrReadsHalfChannelsAndOffsetDataWindows) {
  // Written with Imf directly, as other tools would: half R, float G, data window origin (10, 20).
  constexpr int kW = 3, kH = 2;
  const Imath::Box2i dw(Imath::V2i(10, 20), Imath::V2i(10 + kW - 1, 20 + kH - 1));
  Imf::Header header(dw, dw);
  header.channels().insert("R", Imf::Channel(Imf::HALF));
  header.channels().insert("G", Imf::Channel(Imf::FLOAT));
  std::vector<half> r(kW * kH);
  std::vector<float> g(kW * kH);
  for (int i = 0; i < kW * kH; ++i) {
    r[i] = half(0.5f * i);  // exact in half
    g[i] = -1.0f - i;
  }
  const fs::path p = dir_ / "half.exr";
  {
    Imf::OutputFile out(p.c_str(), header);
    Imf::FrameBuffer fb;
    fb.insert("R", Imf::Slice::Make(Imf::HALF, r.data(), dw));
    fb.insert("G", Imf::Slice::Make(Imf::FLOAT, g.data(), dw));
    out.setFrameBuffer(fb);
    out.writePixels(kH);
  }
  const ExrImage img = read_exr(p);
  EXPECT_EQ(img.width, kW);
  EXPECT_EQ(img.height, kH);
  for (int i = 0; i < kW * kH; ++i) {
    EXPECT_EQ(img.channel("R")[i], 0.5f * i) << i;
    EXPECT_EQ(img.channel("G")[i], -1.0f - i) << i;
  }
}

TEST_F(ImageFileTest, ExrWriteErrors) {
  const std::vector<float> plane(12, 1.0f);
  expect_contains(error_of([&] {
                    write_exr(dir_ / "e.exr", 0, 3, {{"R", plane.data()}});
                  }),
                  {"e.exr", "0x3", "1..16384"});
  expect_contains(error_of([&] { write_exr(dir_ / "e.exr", 16385, 1, {{"R", plane.data()}}); }), {"e.exr", "16385x1"});
  expect_contains(error_of([&] { write_exr(dir_ / "e.exr", 4, 3, {}); }), {"e.exr", "no channels"});
  expect_contains(error_of([&] {
                    write_exr(dir_ / "e.exr", 4, 3, {{"R", plane.data()}, {"R", plane.data()}});
                  }),
                  {"e.exr", "'R' given twice"});
  expect_contains(error_of([&] { write_exr(dir_ / "e.exr", 4, 3, {{"R", nullptr}}); }), {"e.exr", "'R'", "null"});
  expect_contains(error_of([&] { write_exr(dir_ / "missing_dir" / "e.exr", 4, 3, {{"R", plane.data()}}); }), {"e.exr"});
  EXPECT_EQ(entries(), 0u) << "failed writes must leave nothing behind";
}

TEST_F(ImageFileTest, ExrReadErrors) {
  expect_contains(error_of([&] { read_exr(dir_ / "none.exr"); }), {"none.exr", "cannot open"});
  std::ofstream(dir_ / "text.exr") << "this is not an image";
  expect_contains(error_of([&] { read_exr(dir_ / "text.exr"); }), {"text.exr", "OpenEXR"});
  // A complete file cut in half: the header parses, the pixels do not.
  const std::vector<float> plane = random_plane(64 * 64, 3);
  write_exr(dir_ / "full.exr", 64, 64, {{"R", plane.data()}});
  std::ifstream in(dir_ / "full.exr", std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  std::ofstream(dir_ / "cut.exr", std::ios::binary).write(bytes.data(), static_cast<std::streamsize>(bytes.size() / 2));
  expect_contains(error_of([&] { read_exr(dir_ / "cut.exr"); }), {"cut.exr"});
}

TEST_F(ImageFileTest, RgbWeightsInterleaveAndCheckSize) {
  constexpr int kW = 7, kH = 5;
  const auto r = random_plane(kW * kH, 1), g = random_plane(kW * kH, 2), b = random_plane(kW * kH, 3);
  const auto a = random_plane(kW * kH, 4);
  const fs::path p = dir_ / "w.exr";
  write_exr(p, kW, kH, {{"B", b.data()}, {"A", a.data()}, {"R", r.data()}, {"G", g.data()}});
  const std::vector<float> w = read_exr_rgb_weights(p, kW, kH);
  ASSERT_EQ(w.size(), static_cast<size_t>(kW * kH * 3));
  for (int i = 0; i < kW * kH; ++i) {
    EXPECT_EQ(w[i * 3 + 0], r[i]);
    EXPECT_EQ(w[i * 3 + 1], g[i]);
    EXPECT_EQ(w[i * 3 + 2], b[i]);
  }
  expect_contains(error_of([&] { read_exr_rgb_weights(p, 8, 5); }),
                  {"w.exr", "is 7x5", "expected the render size 8x5"});
  expect_contains(error_of([&] { read_exr_rgb_weights(p, 5, 7); }), {"w.exr", "is 7x5", "5x7"});

  write_exr(dir_ / "rg.exr", kW, kH, {{"R", r.data()}, {"G", g.data()}, {"Z", a.data()}});
  expect_contains(error_of([&] { read_exr_rgb_weights(dir_ / "rg.exr", kW, kH); }),
                  {"rg.exr", "no channel 'B'", "G, R, Z"});

  std::vector<float> nan_g = g;
  nan_g[2 * kW + 3] = std::numeric_limits<float>::quiet_NaN();
  write_exr(dir_ / "nan.exr", kW, kH, {{"R", r.data()}, {"G", nan_g.data()}, {"B", b.data()}});
  expect_contains(error_of([&] { read_exr_rgb_weights(dir_ / "nan.exr", kW, kH); }),
                  {"nan.exr", "channel 'G'", "x=3, y=2", "finite"});
}

TEST_F(ImageFileTest, PngClampsRoundsAndWritesRgbOrder) {
  constexpr int kW = 3, kH = 2;
  // [H, W, 3] RGB; pixel (x, y) at index (y*W + x)*3.
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const std::vector<float> rgb = {1.0f, 0.0f, 0.0f, /**/ 0.0f, 1.0f, 0.0f, /**/ 0.0f,   0.0f, 1.0f,
                                  -1.f, 2.0f, 0.5f, /**/ nan,  0.2f, 0.8f, /**/ 0.499f, 1e9f, -0.0f};
  const fs::path p = dir_ / "out.png";
  write_png(p, kW, kH, 3, rgb.data());
  EXPECT_EQ(entries(), 1u);
  const cv::Mat img = cv::imread(p.string(), cv::IMREAD_UNCHANGED);
  ASSERT_EQ(img.type(), CV_8UC3);
  ASSERT_EQ(img.cols, kW);
  ASSERT_EQ(img.rows, kH);
  auto rgb_at = [&](int x, int y) {
    const cv::Vec3b bgr = img.at<cv::Vec3b>(y, x);
    return std::vector<int>{bgr[2], bgr[1], bgr[0]};
  };
  EXPECT_EQ(rgb_at(0, 0), (std::vector<int>{255, 0, 0}));  // red stays red
  EXPECT_EQ(rgb_at(1, 0), (std::vector<int>{0, 255, 0}));
  EXPECT_EQ(rgb_at(2, 0), (std::vector<int>{0, 0, 255}));
  EXPECT_EQ(rgb_at(0, 1), (std::vector<int>{0, 255, 128}));  // clamp, clamp, round(127.5) = 128
  EXPECT_EQ(rgb_at(1, 1), (std::vector<int>{0, 51, 204}));   // NaN -> 0
  EXPECT_EQ(rgb_at(2, 1), (std::vector<int>{127, 255, 0}));  // 0.499*255 = 127.2

  // Grey and RGBA, and a path without the .png extension (the temp file carries it).
  const std::vector<float> grey = {0.0f, 0.25f, 1.0f, 0.75f};
  write_png(dir_ / "grey.image", 2, 2, 1, grey.data());
  const cv::Mat g = cv::imread((dir_ / "grey.image").string(), cv::IMREAD_UNCHANGED);
  ASSERT_EQ(g.type(), CV_8UC1);
  EXPECT_EQ(g.at<unsigned char>(0, 1), 64);  // round(63.75)
  EXPECT_EQ(g.at<unsigned char>(1, 1), 191);
  const std::vector<float> rgba = {1.0f, 0.5f, 0.0f, 0.2f};
  write_png(dir_ / "rgba.png", 1, 1, 4, rgba.data());
  const cv::Mat c4 = cv::imread((dir_ / "rgba.png").string(), cv::IMREAD_UNCHANGED);
  ASSERT_EQ(c4.type(), CV_8UC4);
  const cv::Vec4b bgra = c4.at<cv::Vec4b>(0, 0);
  EXPECT_EQ(bgra, cv::Vec4b(0, 128, 255, 51));
  EXPECT_EQ(entries(), 3u) << "a temporary file was left behind";
}

// Every PNG the program wrote before came from cv::imencode; the libpng encoder must give the same bytes, so outputs
// and their checksums stay as they were. Sizes cover a single pixel, odd widths, and smooth as well as noisy content
// (zlib's RLE and the Sub filter treat them differently); 16-bit covers the byte swap.
TEST_F(ImageFileTest, PngBytesEqualOpenCvs) {
  std::mt19937 rng(14);
  const int sizes[][2] = {{1, 1}, {3, 2}, {17, 5}, {320, 240}, {257, 31}};
  for (const auto& [w, h] : sizes) {
    for (int type : {CV_8UC1, CV_8UC3, CV_8UC4, CV_16UC1, CV_16UC3, CV_16UC4}) {
      for (bool smooth : {false, true}) {
        cv::Mat img(h, w, type);
        if (smooth) {
          for (int y = 0; y < h; ++y)
            for (int x = 0; x < w * img.channels(); ++x) {
              const int v = (x / 7 + y / 3) % 256;
              if (img.depth() == CV_8U)
                img.ptr<unsigned char>(y)[x] = static_cast<unsigned char>(v);
              else
                img.ptr<unsigned short>(y)[x] = static_cast<unsigned short>(v * 257);
            }
        } else {
          cv::randu(img, 0, img.depth() == CV_8U ? 256 : 65536);
        }
        std::vector<unsigned char> want, got;
        ASSERT_TRUE(cv::imencode(".png", img, want));
        ASSERT_TRUE(imencode(".png", img, got));
        EXPECT_TRUE(got == want) << w << "x" << h << " type " << type << (smooth ? " smooth" : " noise") << ": "
                                 << got.size() << " bytes, cv::imencode wrote " << want.size();
      }
    }
  }
  // write_png (float RGB in, no BGR round trip) against what it wrote through OpenCV before.
  std::vector<float> rgb(64 * 48 * 3);
  std::uniform_real_distribution<float> u(-0.1f, 1.1f);
  for (float& v : rgb) v = u(rng);
  write_png(dir_ / "f.png", 64, 48, 3, rgb.data());
  cv::Mat bgr(48, 64, CV_8UC3);
  for (int y = 0; y < 48; ++y)
    for (int x = 0; x < 64; ++x)
      for (int c = 0; c < 3; ++c) {
        const float v = rgb[(y * 64 + x) * 3 + c];
        bgr.at<cv::Vec3b>(y, x)[2 - c] = static_cast<unsigned char>(!(v > 0.0f) ? 0
                                                                    : v >= 1.0f ? 255
                                                                                : std::lround(v * 255.0f));
      }
  std::vector<unsigned char> want;
  ASSERT_TRUE(cv::imencode(".png", bgr, want));
  std::ifstream in(dir_ / "f.png", std::ios::binary);
  const std::vector<unsigned char> got((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_TRUE(got == want) << "write_png: " << got.size() << " bytes, cv::imencode of the same pixels " << want.size();
}

TEST_F(ImageFileTest, PngErrors) {
  const std::vector<float> px(16, 0.5f);
  expect_contains(error_of([&] { write_png(dir_ / "p.png", 2, 2, 2, px.data()); }), {"p.png", "2 channels"});
  expect_contains(error_of([&] { write_png(dir_ / "p.png", 0, 2, 3, px.data()); }), {"p.png", "0x2"});
  expect_contains(error_of([&] { write_png(dir_ / "p.png", 1, 1, 3, nullptr); }), {"p.png", "null"});
  expect_contains(error_of([&] { write_png(dir_ / "no_dir" / "p.png", 1, 1, 3, px.data()); }), {"p.png"});
  EXPECT_EQ(entries(), 0u);
}

}  // namespace
}  // namespace handsplat::io
