// Threshold pixels of the render contract: replays the reference's compositing in double and flags
// every pixel where some α or transmittance lies within kThresholdMargin of a cut-off.
#include "handsplat/ref/raster/ambiguous_pixels.hpp"

#include <algorithm>
#include <cmath>

#include "handsplat/ref/raster/project_gaussians.hpp"
#include "handsplat/render_contract.h"

namespace handsplat::ref {

std::vector<char> ambiguous_pixels(const raster::Camera& cam, const GaussiansD& g) {
  const auto proj = project_reference(cam, g);
  std::vector<int> order;
  for (size_t i = 0; i < proj.size(); ++i)
    if (proj[i].visible) order.push_back(static_cast<int>(i));
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return proj[a].depth < proj[b].depth; });
  std::vector<char> amb(static_cast<size_t>(cam.width) * cam.height, 0);
  for (int j = 0; j < cam.height; ++j)
    for (int i = 0; i < cam.width; ++i) {
      double T = 1.0;
      bool flag = false;
      for (int k : order) {
        const auto& p = proj[k];
        const double dx = p.u - (i + 0.5), dy = p.v - (j + 0.5);
        const double power = -0.5 * (p.conic[0] * dx * dx + p.conic[2] * dy * dy) - p.conic[1] * dx * dy;
        const double raw = g.opacities[k] * std::exp(power);
        if (std::abs(raw - HANDSPLAT_ALPHA_MIN) < kThresholdMargin / HANDSPLAT_ALPHA_LEVELS * 10 ||
            std::abs(raw - HANDSPLAT_ALPHA_MAX) < kThresholdMargin)
          flag = true;
        const double a = std::min(HANDSPLAT_ALPHA_MAX, raw);
        if (power > 0 || a < HANDSPLAT_ALPHA_MIN) continue;
        const double next = T * (1 - a);
        if (std::abs(next - HANDSPLAT_T_MIN) < HANDSPLAT_T_MIN * 1e-3) flag = true;
        if (next < HANDSPLAT_T_MIN) break;
        T = next;
      }
      amb[static_cast<size_t>(j) * cam.width + i] = flag;
    }
  return amb;
}

}  // namespace handsplat::ref
