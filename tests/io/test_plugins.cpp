// Tests for the media plugins (host/io/plugins.cpp, host/plugins/): PNG encoding needs neither module, the
// image-codecs module is loaded on the first decode or non-PNG encode and gives OpenCV's results, and the video
// module stays unloaded until a video is written. One test, since loading is once per process.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "handsplat/io/image_codec.hpp"
#include "handsplat/io/plugins.hpp"
#include "handsplat/io/video.hpp"
#include "support/temp_dir.hpp"

namespace handsplat::io {
namespace {

namespace fs = std::filesystem;

TEST(MediaPlugins, LoadedOnlyWhenNeeded) {
  const test::TempDir tmp = test::TempDir::for_current_test("plugins");
  const fs::path& dir = tmp.path();
  cv::Mat img(9, 13, CV_8UC3);
  cv::randu(img, 0, 256);

  std::vector<unsigned char> png;
  ASSERT_TRUE(imencode(".png", img, png));
  EXPECT_FALSE(plugin::loaded("handsplat_image_codecs")) << "a PNG without parameters is encoded in the process";

  const fs::path file = dir / "a.png";
  std::ofstream(file, std::ios::binary).write(reinterpret_cast<const char*>(png.data()), png.size());
  const cv::Mat back = imread(file, cv::IMREAD_UNCHANGED);
  EXPECT_TRUE(plugin::loaded("handsplat_image_codecs"));
  ASSERT_EQ(back.type(), CV_8UC3);
  EXPECT_EQ(cv::norm(back, img, cv::NORM_INF), 0.0) << "the PNG must decode to the pixels encoded";
  EXPECT_TRUE(imread(dir / "missing.png", cv::IMREAD_COLOR).empty());

  std::vector<unsigned char> jpg;
  ASSERT_TRUE(imencode(".jpg", img, jpg, {cv::IMWRITE_JPEG_QUALITY, 90}));
  EXPECT_GT(jpg.size(), 2u);
  EXPECT_EQ(jpg[0], 0xFF);
  EXPECT_EQ(jpg[1], 0xD8);  // JPEG SOI marker
  EXPECT_FALSE(imencode(".nosuchformat", img, jpg));

  EXPECT_FALSE(plugin::loaded("handsplat_video")) << "nothing wrote a video yet";
  std::string why;
  const std::vector<cv::Mat> frames(3, img);
  if (write_video(dir / "v.avi", frames, 10.0, &why)) EXPECT_TRUE(plugin::loaded("handsplat_video"));
}

}  // namespace
}  // namespace handsplat::io
