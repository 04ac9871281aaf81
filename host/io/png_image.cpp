// PNG encoding through libpng (settings as OpenCV 4's PngEncoder, so the bytes are the same) and the 8-bit writer
// for float images (clamp, round), written atomically through io::write_file_atomically.
// Partners: include/handsplat/io/png_image.hpp, tests/io/test_exr_image.cpp.
#include "handsplat/io/png_image.hpp"

#include <fmt/format.h>
#include <png.h>
#include <zlib.h>

#include <bit>
#include <cmath>
#include <csetjmp>
#include <cstdio>
#include <stdexcept>
#include <string>
#include <string_view>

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

struct PngSink {
  std::vector<unsigned char>* bytes;
  char message[256];
};

void append(png_structp png, png_bytep data, png_size_t n) {
  auto* sink = static_cast<PngSink*>(png_get_io_ptr(png));
  sink->bytes->insert(sink->bytes->end(), data, data + n);
}

void flush(png_structp) {}

// libpng reports errors by longjmp; the message is kept for the exception thrown once control is back in C++.
[[noreturn]] void on_error(png_structp png, png_const_charp message) {
  auto* sink = static_cast<PngSink*>(png_get_error_ptr(png));
  std::snprintf(sink->message, sizeof sink->message, "%s", message);
  png_longjmp(png, 1);
}

void on_warning(png_structp, png_const_charp) {}

// Kept free of objects with destructors: libpng's longjmp may leave it from any call below.
bool encode_rows(PngSink* sink, int width, int height, int channels, int bits, png_bytepp rows, bool bgr) {
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, sink, on_error, on_warning);
  if (png == nullptr) {
    std::snprintf(sink->message, sizeof sink->message, "png_create_write_struct failed");
    return false;
  }
  png_infop info = png_create_info_struct(png);
  if (info == nullptr) {
    png_destroy_write_struct(&png, nullptr);
    std::snprintf(sink->message, sizeof sink->message, "png_create_info_struct failed");
    return false;
  }
  if (setjmp(png_jmpbuf(png)) != 0) {
    png_destroy_write_struct(&png, &info);
    return false;
  }
  png_set_write_fn(png, sink, append, flush);
  // OpenCV's defaults "tuned for speed"; changing any of them changes every PNG byte the program writes.
  png_set_filter(png, PNG_FILTER_TYPE_BASE, PNG_FILTER_SUB);
  png_set_compression_level(png, Z_BEST_SPEED);
  png_set_compression_strategy(png, Z_RLE);
  const int colour = channels == 1 ? PNG_COLOR_TYPE_GRAY : channels == 3 ? PNG_COLOR_TYPE_RGB : PNG_COLOR_TYPE_RGBA;
  png_set_IHDR(png, info, static_cast<png_uint_32>(width), static_cast<png_uint_32>(height), bits, colour,
               PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  png_write_info(png, info);
  if (bgr) png_set_bgr(png);
  if (bits == 16 && std::endian::native == std::endian::little) png_set_swap(png);
  png_write_image(png, rows);
  png_write_end(png, info);
  png_destroy_write_struct(&png, &info);
  return true;
}

}  // namespace

std::vector<unsigned char> encode_png(int width, int height, int channels, int bits, const void* data,
                                      std::size_t stride, bool bgr) {
  if (width < 1 || height < 1 || (channels != 1 && channels != 3 && channels != 4) || (bits != 8 && bits != 16) ||
      data == nullptr || stride < static_cast<std::size_t>(width) * channels * (bits / 8)) {
    throw std::invalid_argument(fmt::format(
        "encode_png: {}x{}, {} channels of {} bits, row stride {}: expected a non-empty image of 1, 3 or 4 channels of "
        "8 or 16 bits with rows at least width*channels*bytes apart{}",
        width, height, channels, bits, stride, data == nullptr ? " (the data pointer is null)" : ""));
  }
  std::vector<png_bytep> rows(static_cast<std::size_t>(height));
  auto* base = static_cast<png_bytep>(const_cast<void*>(data));  // libpng's row type is non-const; it only reads
  for (int y = 0; y < height; ++y) rows[static_cast<std::size_t>(y)] = base + static_cast<std::size_t>(y) * stride;
  std::vector<unsigned char> bytes;
  PngSink sink{&bytes, {}};
  if (!encode_rows(&sink, width, height, channels, bits, rows.data(), bgr))
    throw std::runtime_error(fmt::format("PNG encoding failed: {}", sink.message));
  return bytes;
}

void write_png(const fs::path& path, int width, int height, int channels, const float* data) {
  if (width < 1 || width > kMaxImageSide || height < 1 || height > kMaxImageSide) {
    throw error(path,
                fmt::format("image size {}x{}, expected width and height in 1..{}", width, height, kMaxImageSide));
  }
  if (channels != 1 && channels != 3 && channels != 4) {
    throw error(path, fmt::format("{} channels, expected 1, 3 or 4", channels));
  }
  if (data == nullptr) throw error(path, "no pixel data (null pointer)");
  const std::size_t n = static_cast<std::size_t>(width) * height * channels;
  std::vector<unsigned char> pixels(n);
  for (std::size_t i = 0; i < n; ++i) pixels[i] = to_byte(data[i]);
  std::vector<unsigned char> bytes;
  try {
    bytes = encode_png(width, height, channels, 8, pixels.data(), static_cast<std::size_t>(width) * channels, false);
  } catch (const std::exception& e) {
    throw error(path, fmt::format("PNG write failed: {}", e.what()));
  }
  write_file_atomically(path, std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()));
}

}  // namespace handsplat::io
