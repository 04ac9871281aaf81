// io::imread / io::imencode: PNG encoding in the process through libpng, the rest through the image-codecs plugin.
// Partners: include/handsplat/io/image_codec.hpp, host/io/png_image.cpp, host/plugins/image_codecs.cpp.
#include "handsplat/io/image_codec.hpp"

#include <cctype>

#include "handsplat/io/plugins.hpp"
#include "handsplat/io/png_image.hpp"

namespace handsplat::io {

cv::Mat imread(const std::filesystem::path& file, int flags) {
  cv::Mat out;
  // cv::imread reports every failure as an empty Mat; the plugin's message adds nothing a caller could act on.
  if (!plugin::image_codecs().read(file.string(), flags, &out).empty()) return {};
  return out;
}

bool imencode(const std::string& ext, const cv::Mat& img, std::vector<unsigned char>& buf,
              const std::vector<int>& params) {
  std::string lower = ext;
  for (char& c : lower) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  const int channels = img.channels();
  if ((lower == ".png" || lower == "png") && params.empty() && !img.empty() && img.dims == 2 &&
      (img.depth() == CV_8U || img.depth() == CV_16U) && (channels == 1 || channels == 3 || channels == 4)) {
    buf = encode_png(img.cols, img.rows, channels, img.depth() == CV_8U ? 8 : 16, img.data, img.step[0], true);
    return true;
  }
  return plugin::image_codecs().encode(ext, img, params, &buf).empty();
}

}  // namespace handsplat::io
