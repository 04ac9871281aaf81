// 8-bit PNG previews of float images (clamp to [0, 1], round, write atomically) and the PNG encoder every PNG the
// program writes goes through: libpng directly, with OpenCV's own encoder settings, so the bytes equal what
// cv::imencode(".png") wrote and the process need not map OpenCV's imgcodecs (and the ~120 libraries behind it).
// Partners: host/io/png_image.cpp, tested in tests/io/test_exr_image.cpp (the image-file tests).
#pragma once

#include <cstddef>
#include <filesystem>
#include <vector>

namespace handsplat::io {

// `data` is [height, width, channels] interleaved, channels 1 (grey), 3 (RGB) or 4 (RGBA), values written as
// round(clamp(v, 0, 1) * 255) with NaN written as 0; no gamma is applied (3DGS colours are display values).
// Throws naming the file for sizes outside 1..16384, another channel count, null data or a failed write.
void write_png(const std::filesystem::path& path, int width, int height, int channels, const float* data);

// PNG bytes of an image of `channels` 1, 3 or 4 and `bits` 8 or 16 (16-bit samples in host order), rows `stride`
// bytes apart; `bgr` says the colour channels are stored B, G, R (OpenCV's order) rather than R, G, B. Zlib level 1,
// the RLE strategy and the Sub filter, as OpenCV 4's encoder does without parameters. Throws std::invalid_argument
// for other shapes and std::runtime_error with libpng's message if encoding fails.
std::vector<unsigned char> encode_png(int width, int height, int channels, int bits, const void* data,
                                      std::size_t stride, bool bgr);

}  // namespace handsplat::io
