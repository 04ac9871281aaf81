// 8-bit PNG writer for float images (clamp, round, RGB->BGR for OpenCV), encoded in memory and written
// atomically through io::write_file_atomically.
// Partners: include/handsplat/io/png_image.hpp, tests/io/test_exr_image.cpp.
#include "handsplat/io/png_image.hpp"

#include <fmt/format.h>

#include <cmath>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <stdexcept>
#include <string_view>
#include <vector>

#include "handsplat/io/atomic_file.hpp"
#include "handsplat/io/camera_json.hpp"  // kMaxImageSide

namespace handsplat::io {
namespace {

namespace fs = std::filesystem;

std::runtime_error error(const fs::path& path, const std::string& what) {
  return std::runtime_error(fmt::format("{}: {}", path.string(), what));
}

unsigned char to_byte(float v) {
  if (!(v > 0.0f)) return 0;  // also NaN
  if (v >= 1.0f) return 255;
  return static_cast<unsigned char>(std::lround(v * 255.0f));
}

}  // namespace

void write_png(const fs::path& path, int width, int height, int channels, const float* data) {
  if (width < 1 || width > kMaxImageSide || height < 1 || height > kMaxImageSide) {
    throw error(path,
                fmt::format("image size {}x{}, expected width and height in 1..{}", width, height, kMaxImageSide));
  }
  if (channels != 1 && channels != 3 && channels != 4) {
    throw error(path, fmt::format("{} channels, expected 1, 3 or 4", channels));
  }
  if (data == nullptr) throw error(path, "no pixel data (null pointer)");
  cv::Mat img(height, width, CV_8UC(channels));
  // OpenCV stores BGR(A); ours is RGB(A), so channels 0 and 2 swap.
  const int order[4] = {channels >= 3 ? 2 : 0, 1, 0, 3};
  for (int y = 0; y < height; ++y) {
    unsigned char* row = img.ptr<unsigned char>(y);
    for (int x = 0; x < width; ++x) {
      const float* px = data + (static_cast<size_t>(y) * width + x) * channels;
      for (int c = 0; c < channels; ++c) row[x * channels + c] = to_byte(px[order[c]]);
    }
  }
  // Encoded in memory with an explicit ".png" codec, so the output name needs no particular extension.
  std::vector<unsigned char> bytes;
  bool ok = false;
  std::string why = "cv::imencode returned false";
  try {
    ok = cv::imencode(".png", img, bytes);
  } catch (const cv::Exception& e) {
    why = e.what();
  }
  if (!ok) throw error(path, fmt::format("PNG write failed: {}", why));
  write_file_atomically(path, std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()));
}

}  // namespace handsplat::io
