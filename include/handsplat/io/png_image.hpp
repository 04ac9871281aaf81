// 8-bit PNG previews of float images: clamp to [0, 1], round, encode with OpenCV, write atomically.
// Partners: host/io/png_image.cpp, tested in tests/io/test_exr_image.cpp (the image-file tests).
#pragma once

#include <filesystem>

namespace handsplat::io {

// `data` is [height, width, channels] interleaved, channels 1 (grey), 3 (RGB) or 4 (RGBA), values written as
// round(clamp(v, 0, 1) * 255) with NaN written as 0; no gamma is applied (3DGS colours are display values).
// Throws naming the file for sizes outside 1..16384, another channel count, null data or a failed write.
void write_png(const std::filesystem::path& path, int width, int height, int channels, const float* data);

}  // namespace handsplat::io
