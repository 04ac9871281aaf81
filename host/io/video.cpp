// Video writer: validate the frames, then try each encoder the container allows on a staged temporary file
// until one produces a non-empty file. The encoding itself runs in the video plugin (host/plugins/video_writer.cpp),
// loaded on the first video. Partners: include/handsplat/io/video.hpp, tests/io/test_video.cpp.
#include "handsplat/io/video.hpp"

#include <fmt/format.h>

#include <cctype>
#include <cmath>
#include <opencv2/videoio.hpp>  // the cv::VideoCaptureAPIs constants only; the library is the plugin's
#include <span>
#include <stdexcept>
#include <system_error>

#include "handsplat/io/atomic_file.hpp"
#include "handsplat/io/plugins.hpp"

namespace handsplat::io {
namespace {

namespace fs = std::filesystem;

struct Encoder {
  const char* fourcc;
  int api;  // cv::VideoCaptureAPIs
  const char* name;
};

// CAP_ANY lets OpenCV pick FFmpeg where it is built in; the explicit built-in MJPG writer is the fallback for
// OpenCV builds without FFmpeg or GStreamer, and it only writes MJPG into AVI. MJPG is not a valid MP4 tag
// (FFmpeg would silently switch to mp4v), so .mp4 has only mp4v.
constexpr Encoder kAviEncoders[] = {
    {"MJPG", cv::CAP_ANY, "MJPG (any backend)"},
    {"MJPG", cv::CAP_OPENCV_MJPEG, "MJPG (OpenCV built-in writer)"},
    {"mp4v", cv::CAP_ANY, "mp4v (any backend)"},
};
constexpr Encoder kMp4Encoders[] = {
    {"mp4v", cv::CAP_ANY, "mp4v (any backend)"},
};

// Thrown inside the staged write so that write_atomically removes the temporary; its message names the path,
// so write_atomically rethrows it unwrapped and write_video can turn it back into `false`.
struct NoEncoder : std::runtime_error {
  using std::runtime_error::runtime_error;
};

std::string lower_extension(const fs::path& path) {
  std::string ext = path.extension().string();
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return ext;
}

std::invalid_argument bad(const fs::path& path, const std::string& what) {
  return std::invalid_argument(fmt::format("{}: {}", path.string(), what));
}

void check_frames(const fs::path& path, const std::vector<cv::Mat>& frames, double fps) {
  if (frames.empty()) throw bad(path, "no frames to write");
  if (!std::isfinite(fps) || fps <= 0) throw bad(path, fmt::format("fps {}, expected a finite value > 0", fps));
  const cv::Size size = frames.front().size();
  for (size_t i = 0; i < frames.size(); ++i) {
    const cv::Mat& f = frames[i];
    if (f.empty()) throw bad(path, fmt::format("frame {} is empty", i));
    if (f.type() != CV_8UC3) {
      throw bad(path, fmt::format("frame {} has OpenCV type {}, expected CV_8UC3 ({})", i, f.type(), CV_8UC3));
    }
    if (f.size() != size) {
      throw bad(path, fmt::format("frame {} is {}x{}, expected {}x{} like frame 0", i, f.cols, f.rows, size.width,
                                  size.height));
    }
  }
}

// Returns an empty string on success, otherwise why this encoder failed. VideoWriter reports most failures
// only through isOpened() and a silent write, so a non-empty file is the success test.
std::string try_encoder(const fs::path& tmp, const Encoder& encoder, const std::vector<cv::Mat>& frames, double fps) {
  // cv::VideoWriter::fourcc's packing, without linking videoio for it.
  const int fourcc = (encoder.fourcc[0] & 255) | ((encoder.fourcc[1] & 255) << 8) | ((encoder.fourcc[2] & 255) << 16) |
                     ((encoder.fourcc[3] & 255) << 24);
  const std::string failure = plugin::video_writer().write(tmp.string(), encoder.api, fourcc, fps, frames);
  if (!failure.empty()) return failure;
  std::error_code ec;
  const auto bytes = fs::file_size(tmp, ec);
  if (ec || bytes == 0) return "it wrote an empty file";
  return {};
}

}  // namespace

bool write_video(const fs::path& path, const std::vector<cv::Mat>& frames_rgb, double fps, std::string* why) {
  const std::string ext = lower_extension(path);
  std::span<const Encoder> encoders;
  if (ext == ".avi") {
    encoders = kAviEncoders;
  } else if (ext == ".mp4") {
    encoders = kMp4Encoders;
  } else {
    throw bad(path, fmt::format("extension '{}', expected .avi or .mp4", path.extension().string()));
  }
  check_frames(path, frames_rgb, fps);
  // A missing folder would otherwise look like "no encoder works" and be shrugged off as a warning.
  const fs::path dir = path.parent_path();
  if (!dir.empty() && !fs::is_directory(dir)) {
    throw std::runtime_error(fmt::format("{}: folder {} does not exist", path.string(), dir.string()));
  }

  try {
    write_atomically(path, [&](const fs::path& tmp) {
      try {
        plugin::video_writer();
      } catch (const std::runtime_error& e) {
        throw NoEncoder(fmt::format("{}: no video encoder ({})", path.string(), e.what()));
      }
      std::string failures;
      for (const Encoder& encoder : encoders) {
        const std::string failure = try_encoder(tmp, encoder, frames_rgb, fps);
        if (failure.empty()) return;
        failures += fmt::format("{}{}: {}", failures.empty() ? "" : "; ", encoder.name, failure);
      }
      throw NoEncoder(fmt::format("{}: no video encoder worked ({})", path.string(), failures));
    });
  } catch (const NoEncoder& e) {
    if (why != nullptr) *why = e.what();
    return false;
  }
  if (why != nullptr) why->clear();
  return true;
}

}  // namespace handsplat::io
