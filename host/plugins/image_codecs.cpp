// The image-codecs plugin: cv::imread and cv::imencode in a module of their own, so only a process that decodes an
// image (or encodes one other than PNG) maps OpenCV's imgcodecs and what it links. Partners:
// include/handsplat/io/plugins.hpp (the table), host/io/plugins.cpp (the loader), host/io/image_codec.cpp.
#include <opencv2/imgcodecs.hpp>

#include "handsplat/io/plugins.hpp"

namespace {

std::string read(const std::string& file, int flags, cv::Mat* out) {
  try {
    *out = cv::imread(file, flags);
  } catch (const cv::Exception& e) {
    return e.what();
  }
  return out->empty() ? "cv::imread found no image" : "";
}

std::string encode(const std::string& ext, const cv::Mat& img, const std::vector<int>& params,
                   std::vector<unsigned char>* out) {
  try {
    if (!cv::imencode(ext, img, *out, params)) return "cv::imencode returned false";
  } catch (const cv::Exception& e) {
    return e.what();
  }
  return {};
}

constexpr handsplat::io::plugin::ImageCodecs kTable{handsplat::io::plugin::kAbi, read, encode};

}  // namespace

extern "C" __attribute__((visibility("default"))) const void* handsplat_image_codecs() { return &kTable; }
