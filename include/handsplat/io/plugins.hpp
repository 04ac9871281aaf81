// The media plugins: OpenCV's imgcodecs and videoio pull in about 220 shared libraries (GDAL, DICOM, FFmpeg,
// GStreamer, ...), which the dynamic loader would map and relocate at every start of every command. They are linked
// only into two small modules, handsplat_image_codecs and handsplat_video, which the program loads with dlopen the
// first time it decodes an image, encodes one other than PNG, or writes a video.
// Partners: host/io/plugins.cpp (the loader), host/plugins/ (the modules), io::imread/imencode, io::write_video.
#pragma once

#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace handsplat::io::plugin {

// Bumped whenever a table below changes, so a module left over from another build is refused, not called.
inline constexpr int kAbi = 1;

// Each call returns an empty string on success, otherwise what failed (an OpenCV exception's text included).
struct ImageCodecs {
  int abi;
  std::string (*read)(const std::string& file, int flags, cv::Mat* out);  // cv::imread
  std::string (*encode)(const std::string& ext, const cv::Mat& img, const std::vector<int>& params,
                        std::vector<unsigned char>* out);  // cv::imencode
};

struct VideoWriter {
  int abi;
  // Opens `file` with the backend `api` (cv::VideoCaptureAPIs) and `fourcc`, writes every RGB frame, and
  // releases the writer (which finalises the container). An empty result does not promise a non-empty file.
  std::string (*write)(const std::string& file, int api, int fourcc, double fps,
                       const std::vector<cv::Mat>& frames_rgb);
};

// The loaded tables. The module is looked for in $HANDSPLAT_PLUGIN_DIR, then beside the running executable, then in
// the build folder it was built in; throws std::runtime_error naming every place tried and dlopen's reason.
const ImageCodecs& image_codecs();
const VideoWriter& video_writer();

// Whether a module of this name has been loaded into the process (for the start-up tests).
bool loaded(const std::string& module);

}  // namespace handsplat::io::plugin
