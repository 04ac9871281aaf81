// cv::imread and cv::imencode without OpenCV's imgcodecs in the process: PNG encoding goes straight to libpng
// (io::encode_png, byte-identical to OpenCV's), everything else to the image-codecs plugin, loaded on first use.
// Partners: host/io/image_codec.cpp, include/handsplat/io/plugins.hpp.
#pragma once

#include <filesystem>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>  // cv::ImreadModes and cv::ImwriteFlags; the library itself is the plugin's
#include <string>
#include <vector>

namespace handsplat::io {

// As cv::imread(file, flags) (cv::ImreadModes): an empty Mat when the file cannot be read or decoded. Throws
// std::runtime_error only when the image-codecs plugin cannot be loaded.
cv::Mat imread(const std::filesystem::path& file, int flags);

// As cv::imencode(ext, img, buf, params): false when the image cannot be encoded. ".png" without parameters, of
// 8- or 16-bit images with 1, 3 or 4 channels, needs no plugin.
bool imencode(const std::string& ext, const cv::Mat& img, std::vector<unsigned char>& buf,
              const std::vector<int>& params = {});

}  // namespace handsplat::io
