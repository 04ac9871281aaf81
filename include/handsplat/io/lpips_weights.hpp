// The LPIPS-VGG weights folder (format in docs/lpips.md): lpips.json naming the architecture, one
// .npy per convolution weight/bias and per lin layer. Written by tools/convert_lpips.py from
// torchvision's VGG16 and LPIPS v0.1 weights; read here into vgg::LpipsWeights for ops::Lpips.
#pragma once

#include <filesystem>
#include <optional>
#include <string>

#include "handsplat/vgg/network.hpp"

namespace handsplat::io {

inline constexpr const char* kLpipsHeader = "lpips.json";
inline constexpr const char* kLpipsWeightsEnv = "HANDSPLAT_LPIPS_WEIGHTS";

// File names inside the folder, for block b (0-based) and convolution j (0-based) of that block.
std::string lpips_conv_file(int block, int conv, const char* part);  // "conv1_1.weight.npy", part "weight"/"bias"
std::string lpips_lin_file(int block);                               // "lin0.npy"

// Reads and validates everything; throws std::runtime_error naming the file, the field, what was
// found and what was expected.
vgg::LpipsWeights load_lpips_weights(const std::filesystem::path& dir);
// Writes the folder (each file atomically); used by tests and by tools that already hold weights.
void save_lpips_weights(const std::filesystem::path& dir, const vgg::LpipsWeights& weights);

// The perceptual term's switch: weights when found, otherwise nullopt and the one warning the
// trainer prints and records in its run summary. `dir` empty: use $HANDSPLAT_LPIPS_WEIGHTS.
// A folder that exists but is malformed still throws: a broken file is an error, not a missing one.
struct LpipsWeightsLookup {
  std::optional<vgg::LpipsWeights> weights;
  std::string warning;  // empty when weights were loaded
  std::filesystem::path source;
};
LpipsWeightsLookup find_lpips_weights(const std::filesystem::path& dir = {});

}  // namespace handsplat::io
