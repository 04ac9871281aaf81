// Diagnostic strips (host/train/diagnostics.cpp) on a tiny synthetic image: the four panels sit side by
// side at the frame's size, the masks panel blends and outlines each agent's colour, the difference
// panel is min(1, 3|render − frame|) inside the union of the masks and black outside, labels touch only
// the panels' top band, frames are sampled evenly, and a DiagnosticWriter writes the files it promises.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "handsplat/train/diagnostics.hpp"
#include "support/temp_dir.hpp"

namespace handsplat::test {
namespace {

namespace fs = std::filesystem;
using train::kDiagnosticDiffGain;
using train::kDiagnosticMaskBlend;
using train::kDiagnosticMaskColours;

constexpr int kW = 12, kH = 10;

// As the strip rounds: in float, round(255 v).
int byte(double v) { return static_cast<int>(std::lround(std::clamp(static_cast<float>(v), 0.f, 1.f) * 255.f)); }

struct Scene {
  cv::Mat frame = cv::Mat(kH, kW, CV_8UC3);
  std::vector<float> render = std::vector<float>(3 * kW * kH);
  std::array<cv::Mat, io::kNumAgents> masks;

  Scene() {
    for (int y = 0; y < kH; ++y)
      for (int x = 0; x < kW; ++x)
        for (int c = 0; c < 3; ++c) {
          frame.at<cv::Vec3b>(y, x)[c] = static_cast<uint8_t>((20 * x + 7 * y + 60 * c) % 256);
          render[static_cast<size_t>(c) * kW * kH + static_cast<size_t>(y) * kW + x] =
              static_cast<float>(0.05 * x + 0.03 * y + 0.2 * c - 0.1);  // below 0 and above 1 somewhere
        }
    for (auto& m : masks) m = cv::Mat::zeros(kH, kW, CV_8UC1);
    masks[0](cv::Rect(1, 1, 4, 4)).setTo(1);    // right: a 4x4 square, interior 2x2 at (2..3, 2..3)
    masks[1](cv::Rect(6, 5, 5, 4)).setTo(255);  // left
    masks[2] = cv::Mat();                       // object absent
  }
  float r(int x, int y, int c) const {
    return std::clamp(render[static_cast<size_t>(c) * kW * kH + static_cast<size_t>(y) * kW + x], 0.f, 1.f);
  }
};

TEST(Diagnostics, PanelLayoutAndPixelMaths) {
  const Scene s;
  const cv::Mat strip = train::diagnostic_strip(s.frame, s.render, s.masks);
  ASSERT_EQ(strip.type(), CV_8UC3);
  ASSERT_EQ(strip.cols, 4 * kW);
  ASSERT_EQ(strip.rows, kH);
  auto px = [&](int panel, int x, int y, int c) { return static_cast<int>(strip.at<cv::Vec3b>(y, panel * kW + x)[c]); };
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x) {
      const bool in_r = s.masks[0].at<uint8_t>(y, x) != 0, in_l = s.masks[1].at<uint8_t>(y, x) != 0;
      for (int c = 0; c < 3; ++c) {
        const double fv = s.frame.at<cv::Vec3b>(y, x)[c] / 255.0, rv = s.r(x, y, c);
        EXPECT_EQ(px(0, x, y, c), s.frame.at<cv::Vec3b>(y, x)[c]) << "frame panel " << x << "," << y;
        EXPECT_EQ(px(1, x, y, c), byte(rv)) << "render panel " << x << "," << y;
        const int want_diff = (in_r || in_l) ? byte(std::min(1.0, kDiagnosticDiffGain * std::abs(rv - fv))) : 0;
        EXPECT_NEAR(px(3, x, y, c), want_diff, 1) << "difference panel " << x << "," << y << " channel " << c;
        if (!in_r && !in_l) {
          EXPECT_EQ(px(2, x, y, c), byte(rv)) << "masks panel outside the masks";
        }
      }
    }
  // Interior of the right mask: blended with red; its boundary: pure red.
  for (int c = 0; c < 3; ++c) {
    const double want = (1 - kDiagnosticMaskBlend) * s.r(2, 3, c) + kDiagnosticMaskBlend * kDiagnosticMaskColours[0][c];
    EXPECT_NEAR(px(2, 2, 3, c), byte(want), 1) << "blended interior, channel " << c;
    EXPECT_EQ(px(2, 1, 1, c), byte(kDiagnosticMaskColours[0][c])) << "right mask outline, channel " << c;
    EXPECT_EQ(px(2, 8, 5, c), byte(kDiagnosticMaskColours[1][c])) << "left mask outline, channel " << c;
  }
  // A saturated difference: a render of 1 where the frame is 0 gives 255 inside the masks.
  Scene t;
  t.frame.at<cv::Vec3b>(2, 2) = cv::Vec3b(0, 0, 0);
  for (int c = 0; c < 3; ++c) t.render[static_cast<size_t>(c) * kW * kH + 2 * kW + 2] = 1.f;
  const cv::Mat sat = train::diagnostic_strip(t.frame, t.render, t.masks);
  EXPECT_EQ(sat.at<cv::Vec3b>(2, 3 * kW + 2), cv::Vec3b(255, 255, 255));
  // A render equal to the frame has a black difference panel.
  Scene e;
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x)
      for (int c = 0; c < 3; ++c)
        e.render[static_cast<size_t>(c) * kW * kH + static_cast<size_t>(y) * kW + x] =
            e.frame.at<cv::Vec3b>(y, x)[c] / 255.f;
  const cv::Mat same = train::diagnostic_strip(e.frame, e.render, e.masks);
  EXPECT_EQ(cv::countNonZero(same(cv::Rect(3 * kW, 0, kW, kH)).reshape(1)), 0);
}

TEST(Diagnostics, LabelsOnlyTouchTheTopBand) {
  const int W = 96, H = 80;
  cv::Mat frame(H, W, CV_8UC3, cv::Scalar(90, 120, 150));
  std::vector<float> render(3 * W * H, 0.4f);
  std::array<cv::Mat, io::kNumAgents> masks;
  for (auto& m : masks) m = cv::Mat::zeros(H, W, CV_8UC1);
  masks[2](cv::Rect(10, 30, 40, 30)).setTo(1);
  const train::DiagnosticLabels labels{"single", 12, 23.456};
  const cv::Mat plain = train::diagnostic_strip(frame, render, masks);
  const cv::Mat text = train::diagnostic_strip(frame, render, masks, &labels);
  ASSERT_EQ(text.size(), plain.size());
  cv::Mat diff;
  cv::absdiff(plain, text, diff);
  cv::Mat any;
  cv::cvtColor(diff, any, cv::COLOR_RGB2GRAY);
  const int band = H / 4;
  EXPECT_EQ(cv::countNonZero(any(cv::Rect(0, band, 4 * W, H - band))), 0) << "text below the top band";
  for (int panel = 0; panel < 4; ++panel)
    EXPECT_GT(cv::countNonZero(any(cv::Rect(panel * W, 0, W, band))), 10) << "no label on panel " << panel;
}

TEST(Diagnostics, EvenlySpacedFrames) {
  EXPECT_EQ(train::diagnostic_frame_indices(48, 4), (std::vector<int>{0, 16, 31, 47}));
  EXPECT_EQ(train::diagnostic_frame_indices(5, 2), (std::vector<int>{0, 4}));
  EXPECT_EQ(train::diagnostic_frame_indices(7, 1), (std::vector<int>{3}));
  EXPECT_EQ(train::diagnostic_frame_indices(3, 8), (std::vector<int>{0, 1, 2}));
  EXPECT_TRUE(train::diagnostic_frame_indices(10, 0).empty());
  EXPECT_TRUE(train::diagnostic_frame_indices(0, 4).empty());
}

TEST(Diagnostics, BadSizesAreRefusedByName) {
  const Scene s;
  std::vector<float> short_render(s.render.begin(), s.render.end() - 1);
  try {
    train::diagnostic_strip(s.frame, short_render, s.masks);
    FAIL() << "a short render was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("render"), std::string::npos) << e.what();
  }
  auto masks = s.masks;
  masks[1] = cv::Mat::zeros(kH + 1, kW, CV_8UC1);
  try {
    train::diagnostic_strip(s.frame, s.render, masks);
    FAIL() << "a mis-sized mask was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("left mask"), std::string::npos) << e.what();
  }
}

TEST(Diagnostics, WriterWritesSampledStripsAndTheStack) {
  TempDir dir("diagnostics");
  const Scene s;
  io::Sequence seq;
  seq.agents = {io::Agent::kRight, io::Agent::kLeft};
  for (int t = 0; t < 5; ++t) {
    io::SequenceFrame f;
    f.source_index = 10 + t;
    f.image = s.frame.clone();
    f.masks = s.masks;
    seq.frames.push_back(f);
  }
  fs::create_directories(dir.path() / "diagnostics" / "single");
  std::ofstream(dir.path() / "diagnostics" / "single" / "stale.png") << "x";
  train::DiagnosticWriter w(dir.path(), "single", seq, 3);
  EXPECT_FALSE(fs::exists(dir.path() / "diagnostics" / "single" / "stale.png")) << "an earlier run's file was kept";
  int added = 0;
  for (int t = 0; t < 5; ++t)
    if (w.wants(t)) {
      w.add(t, s.render, 20.0);
      ++added;
    }
  w.finish();
  EXPECT_EQ(added, 3);
  for (int src : {10, 12, 14}) {
    const cv::Mat png = cv::imread((dir.path() / "diagnostics" / "single" / fmt::format("{:06d}.png", src)).string());
    ASSERT_FALSE(png.empty()) << src;
    EXPECT_EQ(png.cols, 4 * kW);
    EXPECT_EQ(png.rows, kH);
  }
  const cv::Mat stack = cv::imread((dir.path() / "diagnostics" / "single.png").string());
  ASSERT_FALSE(stack.empty());
  EXPECT_EQ(stack.cols, 4 * kW);
  EXPECT_EQ(stack.rows, 3 * kH);
  // Count 0 writes nothing.
  train::DiagnosticWriter none(dir.path(), "joint", seq, 0);
  EXPECT_FALSE(none.wants(0));
  none.finish();
  EXPECT_FALSE(fs::exists(dir.path() / "diagnostics" / "joint.png"));
}

}  // namespace
}  // namespace handsplat::test
