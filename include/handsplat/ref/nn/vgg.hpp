// The double-precision reference of the LPIPS-VGG network (description and weights in
// vgg/network.hpp): conv3x3 (pad 1), ReLU, 2x2 max-pool, LPIPS layer distance, whole
// LPIPS forward and backward. Partners: kernels/nn/*.cl, kernels/loss/lpips.cl, ops/nn/layers.hpp,
// ops/loss/lpips.hpp (device), io/lpips_weights.hpp (file format), docs/lpips.md.
#pragma once

#include <cstdint>
#include <vector>

#include "handsplat/vgg/network.hpp"

namespace handsplat::ref::nn {

// The network's description and weights are plain data one layer down (vgg/network.hpp); the
// reference names them here so that its signatures read as before.
using vgg::ConvParams;
using vgg::kLpipsEps;
using vgg::kLpipsScale;
using vgg::kLpipsShift;
using vgg::LpipsWeights;
using vgg::VggConfig;

// He-style random weights with a fixed seed, for tests and benchmarks (no pretrained weights ship).
LpipsWeights random_lpips_weights(const VggConfig& config, uint32_t seed);

// All tensors planar [C, H, W], row-major.
std::vector<double> conv3x3_forward(const std::vector<double>& in, int h, int w, const ConvParams& p, bool relu);
// dL/d(in) of the convolution (bias and ReLU excluded) given dL/d(out): [cin, h, w].
std::vector<double> conv3x3_backward_input(const std::vector<double>& v_out, int h, int w, const ConvParams& p);
// v *= (out > 0): ReLU backward expressed through the ReLU's output.
void relu_backward(const std::vector<double>& out, std::vector<double>& v);
// Floor semantics: out [c, h/2, w/2]; a trailing odd row/column is dropped.
std::vector<double> maxpool2x2_forward(const std::vector<double>& in, int c, int h, int w);
// Routes each output gradient to the first maximum of its window (row-major scan order).
std::vector<double> maxpool2x2_backward(const std::vector<double>& in, const std::vector<double>& v_out, int c, int h,
                                        int w);

// One LPIPS layer: mean over pixels of sum_c lin_c (u0_c - u1_c)^2 with u = f / (|f| + eps).
// An empty layer (h*w == 0) contributes 0.
double lpips_layer_forward(const std::vector<double>& f0, const std::vector<double>& f1, const std::vector<float>& lin,
                           int c, int h, int w);
// dL/d(f0) scaled by v_loss.
std::vector<double> lpips_layer_backward(const std::vector<double>& f0, const std::vector<double>& f1,
                                         const std::vector<float>& lin, int c, int h, int w, double v_loss);

// Whole LPIPS between pred and target ([in_channels, h, w], values in [0, 1]).
double lpips_forward(const LpipsWeights& weights, const std::vector<double>& pred, const std::vector<double>& target,
                     int h, int w);
// dL/d(pred) times v_loss; target is constant.
std::vector<double> lpips_backward(const LpipsWeights& weights, const std::vector<double>& pred,
                                   const std::vector<double>& target, int h, int w, double v_loss = 1.0);

}  // namespace handsplat::ref::nn
