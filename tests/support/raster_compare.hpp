// Helpers for comparing the device rasterizer with the double-precision reference
// (host/ref/raster/): rendering through the ops API, and finding the pixels where float and double
// may legitimately disagree because some Gaussian sits on a threshold of the contract (α = 1/255,
// the 0.99 cap, or the T·(1 − α) = 1e-4 stop). Those pixels are excluded from exact comparisons.
#pragma once

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <string>
#include <vector>

#include "handsplat/ops/raster/rasterizer.hpp"
#include "handsplat/ref/raster/rasterize.hpp"

namespace handsplat::test {

struct Rendered {
  ops::HostImage image;
  raster::GaussianGrads grads;
  size_t pairs = 0;
};

inline ops::HostImage render_device(ocl::Context& ctx, ocl::Queue& q, const raster::Gaussians& g,
                                    const raster::Camera& cam, const std::vector<float>& bg,
                                    const ops::RasterOptions& opt, size_t* pairs = nullptr) {
  ops::Rasterizer r(ctx, opt);
  ops::DeviceGaussians dg;
  dg.upload(ctx, q, g);
  ops::RasterFrame f;
  r.forward(q, dg, cam, bg, f);
  if (pairs) *pairs = f.pairs;
  return ops::Rasterizer::download(q, f);
}

// Relative margin within which a double-precision quantity counts as "on" a threshold.
constexpr double kThresholdMargin = 1e-4;

inline std::vector<char> ambiguous_pixels(const raster::Camera& cam, const ref::GaussiansD& g) {
  const auto proj = ref::project_reference(cam, g);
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
        if (std::abs(raw - 1.0 / 255) < kThresholdMargin / 255 * 10 || std::abs(raw - 0.99) < kThresholdMargin) flag = true;
        const double a = std::min(0.99, raw);
        if (power > 0 || a < 1.0 / 255) continue;
        const double next = T * (1 - a);
        if (std::abs(next - 1e-4) < 1e-4 * 1e-3) flag = true;
        if (next < 1e-4) break;
        T = next;
      }
      amb[static_cast<size_t>(j) * cam.width + i] = flag;
    }
  return amb;
}

// Compares device planar outputs with the reference's interleaved ones outside `skip`.
inline void expect_image_near(const ops::HostImage& got, const ref::RenderRef& want, const std::vector<char>& skip,
                              double atol, double rtol, const std::string& what) {
  ASSERT_EQ(got.width, want.width);
  ASSERT_EQ(got.height, want.height);
  const int C = want.channels;
  const size_t P = static_cast<size_t>(want.width) * want.height;
  int failures = 0;
  for (size_t p = 0; p < P && failures < 5; ++p) {
    if (!skip.empty() && skip[p]) continue;
    auto check = [&](double g, double w, const char* buf, int c) {
      ASSERT_TRUE(std::isfinite(g)) << what << " " << buf << " pixel " << p << " is not finite";
      if (std::abs(g - w) > atol + rtol * std::abs(w)) {
        ++failures;
        ADD_FAILURE() << what << ": " << buf << "[pixel " << p << " (" << p % want.width << "," << p / want.width
                      << ") ch " << c << "] got " << g << " want " << w << " tol " << atol + rtol * std::abs(w);
      }
    };
    for (int c = 0; c < C; ++c) check(got.color[c * P + p], want.color[p * C + c], "color", c);
    check(got.alpha[p], want.alpha[p], "alpha", 0);
    check(got.depth[p], want.depth[p], "depth", 0);
  }
}

// Elementwise |got − want| <= rtol·|want| + atol_rel·max|want| per buffer.
inline void expect_grads_near(const std::vector<float>& got, const std::vector<double>& want, double rtol,
                              double atol_rel, const std::string& what) {
  ASSERT_EQ(got.size(), want.size()) << what;
  double scale = 0;
  for (double w : want) scale = std::max(scale, std::abs(w));
  int failures = 0;
  for (size_t i = 0; i < got.size() && failures < 5; ++i) {
    ASSERT_TRUE(std::isfinite(got[i])) << what << "[" << i << "] is not finite";
    const double tol = rtol * std::abs(want[i]) + atol_rel * scale + 1e-12;
    if (std::abs(got[i] - want[i]) > tol) {
      ++failures;
      ADD_FAILURE() << what << "[" << i << "] got " << got[i] << " want " << want[i] << " tol " << tol
                    << " (max |want| " << scale << ")";
    }
  }
}

}  // namespace handsplat::test
