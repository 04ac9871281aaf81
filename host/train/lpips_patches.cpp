// Drawing LPIPS's windows. Partners: include/handsplat/train/lpips_patches.hpp.
#include "handsplat/train/lpips_patches.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace handsplat::train {

namespace {

// floor(u·n) in [0, n), for u in [0, 1) and n >= 1 (u rounding up to 1 stays in range).
int index_below(double u, int n) { return std::clamp(static_cast<int>(std::floor(u * n)), 0, n - 1); }

}  // namespace

std::vector<ops::PatchWindow> draw_lpips_patches(const std::vector<float>& mask, int height, int width,
                                                 const LpipsPatchConfig& config,
                                                 const std::function<double(int)>& unit) {
  if (height < 0 || width < 0 || mask.size() != static_cast<size_t>(height) * width)
    throw std::invalid_argument(
        fmt::format("draw_lpips_patches: mask has {} values, expected H*W = {}*{}", mask.size(), height, width));
  if (config.patches < 0 || config.patches > kMaxLpipsPatches || config.patch_size < 1 ||
      !(config.in_mask >= 0 && config.in_mask <= 1))
    throw std::invalid_argument(
        fmt::format("draw_lpips_patches: {} windows of {} pixels, {} in the mask, expected "
                    "0..{} windows of >= 1 pixel and a share in [0, 1]",
                    config.patches, config.patch_size, config.in_mask, kMaxLpipsPatches));
  const int size = std::min({config.patch_size, height, width});
  std::vector<ops::PatchWindow> out;
  if (config.patches == 0 || size < 1) return out;
  std::vector<int> pixels;
  for (int p = 0; p < height * width; ++p)
    if (mask[static_cast<size_t>(p)] > 0.5f) pixels.push_back(p);
  if (pixels.empty()) return out;

  if (unit(0) < config.in_mask) {
    // Distinct centres: the first n steps of a Fisher-Yates shuffle of the mask's pixels.
    const int n = std::min(config.patches, static_cast<int>(pixels.size()));
    for (int k = 0; k < n; ++k) {
      const int j = k + index_below(unit(1 + k), static_cast<int>(pixels.size()) - k);
      std::swap(pixels[static_cast<size_t>(k)], pixels[static_cast<size_t>(j)]);
      const int cx = pixels[static_cast<size_t>(k)] % width, cy = pixels[static_cast<size_t>(k)] / width;
      out.push_back({std::clamp(cx - size / 2, 0, width - size), std::clamp(cy - size / 2, 0, height - size), size});
    }
  } else {
    for (int k = 0; k < config.patches; ++k)
      out.push_back(
          {index_below(unit(1 + 2 * k), width - size + 1), index_below(unit(2 + 2 * k), height - size + 1), size});
  }
  return out;
}

}  // namespace handsplat::train
