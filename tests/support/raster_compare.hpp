// Helpers for comparing the device rasterizer with the double-precision reference
// (host/ref/raster/): rendering through the ops API, and comparing outside the pixels where float and
// double may legitimately disagree (ref::ambiguous_pixels, shared with `handsplat selftest`).
#pragma once

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <string>
#include <vector>

#include "handsplat/ops/raster/rasterizer.hpp"
#include "handsplat/ref/raster/ambiguous_pixels.hpp"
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

using ref::ambiguous_pixels;
using ref::kThresholdMargin;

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
