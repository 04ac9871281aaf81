// Video output for renders and training progress: RGB frames to an .avi (MJPG) or .mp4 (mp4v) file through
// OpenCV's VideoWriter, written atomically. Partners: host/io/video.cpp, tests/io/test_video.cpp.
#pragma once

#include <filesystem>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace handsplat::io {

// Writes `frames_rgb` (each CV_8UC3 in RGB order, all the same size) as a video at `fps` frames per second.
// The container follows the extension of `path` (case-insensitive): ".avi" tries MJPG through any backend,
// then OpenCV's built-in MJPG writer (present even without FFmpeg), then mp4v; ".mp4" tries mp4v. The file is
// staged beside `path` under the same extension and renamed into place, so a reader never sees half a video.
//
// A missing codec is an environment problem, not a bug: it returns false and, when `why` is not null, fills it
// with every attempt's failure, so the caller can warn and carry on; no temporary file is left. Throws
// std::invalid_argument for no frames, an empty frame, a type other than CV_8UC3, mismatched sizes, fps not
// finite and > 0, or another extension; std::runtime_error naming the file when its folder does not exist or
// the final rename fails.
bool write_video(const std::filesystem::path& path, const std::vector<cv::Mat>& frames_rgb, double fps,
                 std::string* why);

}  // namespace handsplat::io
