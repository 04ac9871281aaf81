// Tests for the video writer (host/io/video.cpp): .avi and .mp4 read back with cv::VideoCapture (frame count,
// RGB order and approximate colours), replacement of an existing file, the `false` path leaving no temporary,
// and the argument errors.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <opencv2/core.hpp>
#include <opencv2/videoio.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "handsplat/io/video.hpp"
#include "support/skip.hpp"
#include "support/temp_dir.hpp"

namespace handsplat::io {
namespace {

namespace fs = std::filesystem;

constexpr int kWidth = 64;
constexpr int kHeight = 48;
constexpr double kFps = 10.0;
// MJPG and mp4v are lossy; flat colours survive within a few levels (chroma subsampling rounds them).
constexpr double kColourTolerance = 10.0;

// Distinct RGB colours, each channel away from 0 and 255 so clipping cannot hide an error, and with a
// different channel dominant per frame so a swapped RGB/BGR order fails.
const std::array<cv::Vec3b, 5> kColours = {cv::Vec3b(200, 40, 40), cv::Vec3b(40, 200, 40), cv::Vec3b(40, 40, 200),
                                           cv::Vec3b(200, 200, 60), cv::Vec3b(120, 60, 180)};

std::vector<cv::Mat> colour_frames() {
  std::vector<cv::Mat> frames;
  for (const cv::Vec3b& c : kColours) frames.emplace_back(kHeight, kWidth, CV_8UC3, cv::Scalar(c[0], c[1], c[2]));
  return frames;
}

class VideoTest : public ::testing::Test {
 protected:
  std::vector<std::string> entries() const { return tmp_.entries(); }

  // Reads every frame back and compares its mean colour (converted to RGB) with kColours.
  static void expect_colour_frames(const fs::path& path) {
    cv::VideoCapture capture(path.string());
    ASSERT_TRUE(capture.isOpened()) << path;
    std::vector<cv::Mat> got;
    for (cv::Mat frame; capture.read(frame);) got.push_back(frame.clone());
    ASSERT_EQ(got.size(), kColours.size()) << path << ": frames read back";
    for (size_t i = 0; i < got.size(); ++i) {
      ASSERT_EQ(got[i].cols, kWidth);
      ASSERT_EQ(got[i].rows, kHeight);
      const cv::Scalar bgr = cv::mean(got[i]);
      for (int ch = 0; ch < 3; ++ch) {
        const double want = kColours[i][ch];
        const double have = bgr[2 - ch];
        EXPECT_LE(std::abs(have - want), kColourTolerance) << path.filename() << " frame " << i << " channel "
                                                           << "RGB"[ch] << ": got " << have << ", want " << want;
      }
    }
  }

  test::TempDir tmp_ = test::TempDir::for_current_test("video");
  const fs::path& dir_ = tmp_.path();
};

TEST_F(VideoTest, AviReadsBackWithFrameCountAndColours) {
  const fs::path p = dir_ / "out.avi";
  std::string why = "stale";
  ASSERT_TRUE(write_video(p, colour_frames(), kFps, &why)) << why;
  EXPECT_TRUE(why.empty()) << why;
  expect_colour_frames(p);
  EXPECT_EQ(entries(), std::vector<std::string>{"out.avi"});  // the staged temporary is gone
}

TEST_F(VideoTest, Mp4ReadsBackWhenTheBackendHasAnEncoder) {
  const fs::path p = dir_ / "out.mp4";
  std::string why;
  if (!write_video(p, colour_frames(), kFps, &why)) HANDSPLAT_SKIP_MISSING_TOOL("no mp4 encoder here: " << why);
  expect_colour_frames(p);
  EXPECT_EQ(entries(), std::vector<std::string>{"out.mp4"});
}

TEST_F(VideoTest, UpperCaseExtensionAndNullWhyAreAccepted) {
  const fs::path p = dir_ / "OUT.AVI";
  ASSERT_TRUE(write_video(p, colour_frames(), kFps, nullptr));
  expect_colour_frames(p);
}

TEST_F(VideoTest, ReplacesAnExistingFile) {
  const fs::path p = dir_ / "out.avi";
  std::ofstream(p) << "not a video";
  ASSERT_TRUE(write_video(p, colour_frames(), kFps, nullptr));
  expect_colour_frames(p);
  EXPECT_EQ(entries().size(), 1u);
}

// Every encoder fails when the staged file cannot be created. The temporary's name is the target's plus a
// prefix and suffix, so a target name just under NAME_MAX (255 on Linux) gives a temporary name over it.
TEST_F(VideoTest, FailureReturnsFalseWithReasonAndLeavesNothing) {
  const fs::path p = dir_ / (std::string(240, 'v') + ".avi");
  std::string why;
  EXPECT_FALSE(write_video(p, colour_frames(), kFps, &why));
  EXPECT_NE(why.find(p.string()), std::string::npos) << why;
  EXPECT_NE(why.find("MJPG"), std::string::npos) << why;  // each attempt is listed
  EXPECT_TRUE(entries().empty());
}

TEST_F(VideoTest, RejectsNoFrames) {
  EXPECT_THROW(write_video(dir_ / "a.avi", {}, kFps, nullptr), std::invalid_argument);
}

TEST_F(VideoTest, RejectsAnEmptyFrame) {
  auto frames = colour_frames();
  frames[2] = cv::Mat();
  EXPECT_THROW(write_video(dir_ / "a.avi", frames, kFps, nullptr), std::invalid_argument);
}

TEST_F(VideoTest, RejectsWrongTypes) {
  auto grey = colour_frames();
  grey[1] = cv::Mat(kHeight, kWidth, CV_8UC1, cv::Scalar(9));
  EXPECT_THROW(write_video(dir_ / "a.avi", grey, kFps, nullptr), std::invalid_argument);
  auto floats = colour_frames();
  floats[0] = cv::Mat(kHeight, kWidth, CV_32FC3, cv::Scalar(0.5, 0.5, 0.5));
  EXPECT_THROW(write_video(dir_ / "a.avi", floats, kFps, nullptr), std::invalid_argument);
  auto rgba = colour_frames();
  rgba[4] = cv::Mat(kHeight, kWidth, CV_8UC4, cv::Scalar(1, 2, 3, 4));
  EXPECT_THROW(write_video(dir_ / "a.avi", rgba, kFps, nullptr), std::invalid_argument);
}

TEST_F(VideoTest, RejectsMismatchedSizes) {
  auto frames = colour_frames();
  frames[3] = cv::Mat(kHeight, kWidth + 2, CV_8UC3, cv::Scalar(1, 2, 3));
  try {
    write_video(dir_ / "a.avi", frames, kFps, nullptr);
    FAIL() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("frame 3"), std::string::npos) << e.what();
  }
}

TEST_F(VideoTest, RejectsBadFpsAndExtension) {
  EXPECT_THROW(write_video(dir_ / "a.avi", colour_frames(), 0.0, nullptr), std::invalid_argument);
  EXPECT_THROW(write_video(dir_ / "a.avi", colour_frames(), -5.0, nullptr), std::invalid_argument);
  EXPECT_THROW(write_video(dir_ / "a.avi", colour_frames(), std::nan(""), nullptr), std::invalid_argument);
  EXPECT_THROW(write_video(dir_ / "a.mkv", colour_frames(), kFps, nullptr), std::invalid_argument);
  EXPECT_THROW(write_video(dir_ / "a", colour_frames(), kFps, nullptr), std::invalid_argument);
}

TEST_F(VideoTest, MissingFolderThrowsNamingTheFile) {
  const fs::path p = dir_ / "missing" / "a.avi";
  try {
    write_video(p, colour_frames(), kFps, nullptr);
    FAIL() << "expected std::runtime_error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(p.string()), std::string::npos) << e.what();
  }
  EXPECT_TRUE(entries().empty());
}

}  // namespace
}  // namespace handsplat::io
