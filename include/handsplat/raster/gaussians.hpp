// Host-side Gaussians in activated form, structure of arrays (the layout the device buffers use).
// Colour is either SH of degree 0..3 (colour = Σ SH·coef + 0.5, clamped below at 0, 3 channels) or
// C raw feature channels composited as they are (RGB is C = 3), chosen by ColorMode.
#pragma once

#include <cstddef>
#include <vector>

namespace handsplat::raster {

enum class ColorKind { kSh, kFeatures };

struct ColorMode {
  ColorKind kind = ColorKind::kFeatures;
  int sh_degree = 0;  // kSh: 0..3
  int channels = 3;   // kFeatures: C >= 1; kSh: always 3

  static ColorMode sh(int degree) { return {ColorKind::kSh, degree, 3}; }
  static ColorMode features(int c) { return {ColorKind::kFeatures, 0, c}; }
  int sh_coeffs() const { return (sh_degree + 1) * (sh_degree + 1); }
  // Floats per Gaussian in `colors`: SH: coeffs*3, laid out [coeff][channel]; features: C.
  int floats_per_gaussian() const { return kind == ColorKind::kSh ? sh_coeffs() * 3 : channels; }
  int output_channels() const { return kind == ColorKind::kSh ? 3 : channels; }
};

struct Gaussians {
  ColorMode color_mode;
  std::vector<float> means;      // [n, 3] world space
  std::vector<float> quats;      // [n, 4] (w, x, y, z); normalised by the renderer, need not be unit
  std::vector<float> scales;     // [n, 3] standard deviations (activated, > 0)
  std::vector<float> opacities;  // [n] in (0, 1)
  std::vector<float> colors;     // [n, color_mode.floats_per_gaussian()]

  size_t size() const { return opacities.size(); }
  void resize(size_t n) {
    means.resize(n * 3);
    quats.resize(n * 4);
    scales.resize(n * 3);
    opacities.resize(n);
    colors.resize(n * static_cast<size_t>(color_mode.floats_per_gaussian()));
  }
};

// dL/d of every Gaussians field, same shapes.
struct GaussianGrads {
  std::vector<float> means, quats, scales, opacities, colors;
};

}  // namespace handsplat::raster
