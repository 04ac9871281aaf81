// Side-by-side diagnostic strips (include/handsplat/train/diagnostics.hpp): panel maths on floats, one
// rounding to 8 bits, labels with cv::putText, PNGs written atomically. Called from the evaluation pass
// of host/train/outputs.cpp; tested in tests/train/test_diagnostics.cpp.
#include "handsplat/train/diagnostics.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <string_view>

#include "handsplat/io/atomic_file.hpp"
#include "handsplat/io/image_codec.hpp"

namespace handsplat::train {

namespace fs = std::filesystem;

namespace {

uint8_t to_byte(float v) {
  if (!(v > 0.f)) return 0;  // also NaN
  if (v >= 1.f) return 255;
  return static_cast<uint8_t>(std::lround(v * 255.f));
}

// White text with a dark outline, so it reads over any panel; scaled with the panel width.
void label(cv::Mat& strip, int panel, int width, const std::string& text) {
  const double scale = std::clamp(width / 600.0, 0.3, 1.2);
  const int font = cv::FONT_HERSHEY_SIMPLEX, thickness = 1;
  int baseline = 0;
  const cv::Size size = cv::getTextSize(text, font, scale, thickness, &baseline);
  const cv::Point at(panel * width + 3, 3 + size.height);
  cv::putText(strip, text, at, font, scale, cv::Scalar(0, 0, 0), thickness + 2, cv::LINE_AA);
  cv::putText(strip, text, at, font, scale, cv::Scalar(255, 255, 255), thickness, cv::LINE_AA);
}

}  // namespace

std::vector<int> diagnostic_frame_indices(int num_frames, int count) {
  std::vector<int> out;
  if (num_frames <= 0 || count <= 0) return out;
  if (count >= num_frames) {
    for (int t = 0; t < num_frames; ++t) out.push_back(t);
    return out;
  }
  if (count == 1) return {(num_frames - 1) / 2};
  for (int i = 0; i < count; ++i)
    out.push_back(static_cast<int>(std::lround(static_cast<double>(i) * (num_frames - 1) / (count - 1))));
  return out;
}

cv::Mat diagnostic_strip(const cv::Mat& frame, const std::vector<float>& render,
                         const std::array<cv::Mat, io::kNumAgents>& masks, const DiagnosticLabels* labels) {
  const int W = frame.cols, H = frame.rows;
  if (frame.type() != CV_8UC3 || W < 1 || H < 1)
    throw std::invalid_argument(
        fmt::format("diagnostic_strip: frame is {}x{} of type {}, expected 8-bit RGB", W, H, frame.type()));
  const size_t P = static_cast<size_t>(W) * H;
  if (render.size() != 3 * P)
    throw std::invalid_argument(
        fmt::format("diagnostic_strip: render has {} floats, expected 3*{}*{} = {}", render.size(), W, H, 3 * P));
  for (size_t a = 0; a < masks.size(); ++a) {
    const cv::Mat& m = masks[a];
    if (!m.empty() && (m.type() != CV_8UC1 || m.cols != W || m.rows != H))
      throw std::invalid_argument(
          fmt::format("diagnostic_strip: the {} mask is {}x{} of type {}, expected {}x{} CV_8UC1",
                      io::agent_name(io::kAllAgents[a]), m.cols, m.rows, m.type(), W, H));
  }
  auto in = [&](size_t a, int x, int y) { return !masks[a].empty() && masks[a].at<uint8_t>(y, x) != 0; };
  cv::Mat strip(H, kDiagnosticPanels * W, CV_8UC3);
  for (int y = 0; y < H; ++y) {
    const auto* f = frame.ptr<cv::Vec3b>(y);
    auto* row = strip.ptr<cv::Vec3b>(y);
    for (int x = 0; x < W; ++x) {
      const size_t p = static_cast<size_t>(y) * W + x;
      float r[3], blend[3] = {0.f, 0.f, 0.f};
      for (int c = 0; c < 3; ++c) {
        const float v = render[c * P + p];
        r[c] = std::isfinite(v) ? std::clamp(v, 0.f, 1.f) : 0.f;
      }
      bool covered = false;
      const std::array<float, 3>* edge = nullptr;
      for (size_t a = 0; a < masks.size(); ++a) {
        if (!in(a, x, y)) continue;
        covered = true;
        for (int c = 0; c < 3; ++c) blend[c] += kDiagnosticMaskColours[a][static_cast<size_t>(c)];
        const bool boundary = (x > 0 && !in(a, x - 1, y)) || (x + 1 < W && !in(a, x + 1, y)) ||
                              (y > 0 && !in(a, x, y - 1)) || (y + 1 < H && !in(a, x, y + 1));
        if (boundary) edge = &kDiagnosticMaskColours[a];
      }
      for (int c = 0; c < 3; ++c) {
        const float frame_v = static_cast<float>(f[x][c]) / 255.f;
        row[x][c] = f[x][c];
        row[W + x][c] = to_byte(r[c]);
        float m = r[c];
        if (covered) m = (1.f - kDiagnosticMaskBlend) * r[c] + kDiagnosticMaskBlend * blend[c];
        if (edge) m = (*edge)[static_cast<size_t>(c)];
        row[2 * W + x][c] = to_byte(m);
        row[3 * W + x][c] = covered ? to_byte(kDiagnosticDiffGain * std::abs(r[c] - frame_v)) : 0;
      }
    }
  }
  if (labels) {
    label(strip, 0, W, fmt::format("frame {}", labels->frame));
    label(
        strip, 1, W,
        labels->psnr_db ? fmt::format("{} {:.2f} dB", labels->stage, *labels->psnr_db) : labels->stage + " (no mask)");
    label(strip, 2, W, "masks R L O");
    label(strip, 3, W, fmt::format("|diff| x{:g}", kDiagnosticDiffGain));
  }
  return strip;
}

cv::Mat stack_strips(const std::vector<cv::Mat>& strips) {
  if (strips.empty()) return {};
  for (const auto& s : strips)
    if (s.size() != strips[0].size() || s.type() != strips[0].type())
      throw std::invalid_argument(
          fmt::format("stack_strips: a {}x{} strip among {}x{} ones", s.cols, s.rows, strips[0].cols, strips[0].rows));
  cv::Mat out;
  cv::vconcat(strips, out);
  return out;
}

void write_png_rgb8(const fs::path& path, const cv::Mat& rgb) {
  if (rgb.empty() || (rgb.type() != CV_8UC3 && rgb.type() != CV_8UC1))
    throw std::invalid_argument(fmt::format("{}: expected a non-empty 8-bit RGB or grey image", path.string()));
  cv::Mat bgr;
  if (rgb.channels() == 3)
    cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
  else
    bgr = rgb;
  std::vector<uchar> bytes;
  if (!io::imencode(".png", bgr, bytes))
    throw std::runtime_error(fmt::format("{}: PNG encoding failed", path.string()));
  fs::create_directories(path.parent_path());
  io::write_file_atomically(path, std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()));
}

DiagnosticWriter::DiagnosticWriter(const fs::path& out_dir, std::string stage, const io::Sequence& sequence, int count)
    : dir_(out_dir / "diagnostics"),
      stage_(std::move(stage)),
      sequence_(&sequence),
      frames_(diagnostic_frame_indices(sequence.num_frames(), count)) {
  if (frames_.empty()) return;
  std::error_code ec;
  fs::remove_all(dir_ / stage_, ec);
  fs::create_directories(dir_ / stage_);
}

bool DiagnosticWriter::wants(int t) const { return std::binary_search(frames_.begin(), frames_.end(), t); }

void DiagnosticWriter::add(int t, const std::vector<float>& render, std::optional<double> psnr_db) {
  if (!wants(t)) return;
  const io::SequenceFrame& f = sequence_->frames.at(static_cast<size_t>(t));
  DiagnosticLabels labels{stage_, f.source_index, psnr_db};
  cv::Mat strip = diagnostic_strip(f.image, render, f.masks, &labels);
  write_png_rgb8(dir_ / stage_ / fmt::format("{:06d}.png", f.source_index), strip);
  strips_.push_back(std::move(strip));
}

void DiagnosticWriter::finish() {
  if (strips_.empty()) return;
  write_png_rgb8(dir_ / (stage_ + ".png"), stack_strips(strips_));
  strips_.clear();
}

}  // namespace handsplat::train
