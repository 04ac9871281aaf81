// Side-by-side diagnostic pictures of a stage (docs/training.md): per sampled frame a strip of four W×H panels,
// input frame | render | masks over the render | |render − frame| ×3 inside the union mask, and one
// picture per stage with every sampled strip stacked. Pure host code (OpenCV core and imgproc); the
// renders come from train/outputs.cpp's evaluation pass. Partners: host/train/diagnostics.cpp,
// tests/train/test_diagnostics.cpp, docs/training.md ("Diagnosing a fit").
#pragma once

#include <array>
#include <filesystem>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "handsplat/io/sequence.hpp"

namespace handsplat::train {

inline constexpr int kDiagnosticPanels = 4;
inline constexpr float kDiagnosticDiffGain = 3.0f;   // |render − frame| is amplified so 1/3 saturates
inline constexpr float kDiagnosticMaskBlend = 0.5f;  // weight of the mask colour over the render
// Mask colours of the masks panel, RGB in [0, 1]: right red, left green, object blue (io::Agent order).
inline constexpr std::array<std::array<float, 3>, io::kNumAgents> kDiagnosticMaskColours = {
    {{1.f, 0.f, 0.f}, {0.f, 1.f, 0.f}, {0.f, 0.f, 1.f}}};

// `count` frame indices evenly spaced over [0, num_frames): first and last included for count >= 2,
// the middle frame for count 1, every frame when count >= num_frames, none for count <= 0.
std::vector<int> diagnostic_frame_indices(int num_frames, int count);

// Text drawn on the panels; without it (nullptr) the panels hold the pixel maths only (tests).
struct DiagnosticLabels {
  std::string stage;              // "initial", "single", "joint"
  int frame = 0;                  // source index of the frame
  std::optional<double> psnr_db;  // the frame's PSNR inside the union of the masks
};

// One strip, CV_8UC3 in RGB order, H × 4W. `frame`: the input frame, CV_8UC3 RGB, W × H. `render`:
// [3, H, W] planar floats (clamped to [0, 1]). `masks`: per agent CV_8UC1 (non-zero = visible), W × H,
// or empty for an absent agent. Panels, left to right:
//   0  the frame;
//   1  the render;
//   2  the render blended with each covering mask's colour, (1 − b)·render + b·Σ colour (clamped),
//      b = kDiagnosticMaskBlend, and the mask's boundary pixels (a 4-neighbour outside it, or the
//      image edge) in the full colour;
//   3  min(1, kDiagnosticDiffGain · |render − frame|) per channel inside the union of the masks,
//      black outside.
// Each value is round(255 · v). Throws std::invalid_argument naming the argument on a size mismatch.
cv::Mat diagnostic_strip(const cv::Mat& frame, const std::vector<float>& render,
                         const std::array<cv::Mat, io::kNumAgents>& masks, const DiagnosticLabels* labels = nullptr);

// The strips stacked top to bottom (all must have one size and type); empty input, empty result.
cv::Mat stack_strips(const std::vector<cv::Mat>& strips);

// Encodes an 8-bit RGB (or grey) image as PNG and writes it atomically (io::write_file_atomically).
void write_png_rgb8(const std::filesystem::path& path, const cv::Mat& rgb);

// Collects a stage's diagnostics during one evaluation pass: wants(t) says whether frame t is sampled,
// add() writes OUT/diagnostics/<stage>/<source index:06d>.png, finish() writes OUT/diagnostics/<stage>.png.
// Construction clears OUT/diagnostics/<stage>/, so an earlier run's frames do not linger. Does nothing
// when `count` is 0.
class DiagnosticWriter {
 public:
  DiagnosticWriter(const std::filesystem::path& out_dir, std::string stage, const io::Sequence& sequence, int count);
  bool wants(int t) const;
  void add(int t, const std::vector<float>& render, std::optional<double> psnr_db);
  void finish();

 private:
  std::filesystem::path dir_;
  std::string stage_;
  const io::Sequence* sequence_;
  std::vector<int> frames_;
  std::vector<cv::Mat> strips_;
};

}  // namespace handsplat::train
