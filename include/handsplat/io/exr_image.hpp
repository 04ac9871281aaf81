// OpenEXR float images: write named 32-bit float planes (the renderer's R, G, B, A, Z) atomically, read
// every channel back by name, and read a W.exr of per-pixel RGB loss weights for `--grad-weights`.
// Partners: host/io/exr_image.cpp, tests/io/test_exr_image.cpp, docs/formats_render.md.
#pragma once

#include <filesystem>
#include <map>
#include <string>
#include <vector>

namespace handsplat::io {

struct ExrChannel {
  std::string name;
  const float* data;  // [height, width] row-major, row 0 at the top
};

// Writes FLOAT channels with lossless ZIP compression, atomically (temp file + rename). Throws naming the
// file for width/height outside 1..16384, empty/duplicate names, null data, or an OpenEXR failure.
void write_exr(const std::filesystem::path& path, int width, int height, const std::vector<ExrChannel>& channels);

struct ExrImage {
  int width = 0;
  int height = 0;
  std::map<std::string, std::vector<float>> channels;  // name -> [height * width], converted to float
  std::string source;

  // The plane of `name`; throws naming the file, the channel and the channels present.
  const std::vector<float>& channel(const std::string& name) const;
  bool has(const std::string& name) const { return channels.count(name) != 0; }
};

// Reads every channel of a scanline or tiled EXR (half, float and uint channels come back as float);
// a data window not at the origin is read as it is (width/height are its size). Throws naming the file for
// a missing/unreadable file, subsampled channels, sides above 16384, or any OpenEXR error.
ExrImage read_exr(const std::filesystem::path& path);

// [height * width * 3] interleaved RGB from channels R, G, B. Throws naming the file when a channel is
// missing, when the size differs from width x height (both sizes in the message), or on NaN/Inf.
std::vector<float> read_exr_rgb_weights(const std::filesystem::path& path, int width, int height);

}  // namespace handsplat::io
