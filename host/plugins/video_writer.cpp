// The video plugin: cv::VideoWriter in a module of its own, so only a process that writes a video maps OpenCV's
// videoio and FFmpeg/GStreamer behind it. Partners: include/handsplat/io/plugins.hpp (the table),
// host/io/plugins.cpp (the loader), host/io/video.cpp (validation, encoder choice, atomic write).
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "handsplat/io/plugins.hpp"

namespace {

std::string write(const std::string& file, int api, int fourcc, double fps, const std::vector<cv::Mat>& frames_rgb) {
  try {
    cv::VideoWriter writer;
    if (!writer.open(file, api, fourcc, fps, frames_rgb.front().size(), true)) return "no backend could open it";
    cv::Mat bgr;
    for (const cv::Mat& frame : frames_rgb) {
      cv::cvtColor(frame, bgr, cv::COLOR_RGB2BGR);  // VideoWriter expects OpenCV's BGR order
      writer.write(bgr);
    }
    writer.release();  // finalises the container index; the file is incomplete before this
  } catch (const cv::Exception& e) {
    return e.err;
  }
  return {};
}

constexpr handsplat::io::plugin::VideoWriter kTable{handsplat::io::plugin::kAbi, write};

}  // namespace

extern "C" __attribute__((visibility("default"))) const void* handsplat_video_writer() { return &kTable; }
