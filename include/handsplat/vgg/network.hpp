// The LPIPS-VGG network's description and frozen weights, plain data shared by the layers that read
// them (io/lpips_weights.hpp), run them on the device (ops/nn/layers.hpp, ops/loss/lpips.hpp) and
// check them (ref/nn/vgg.hpp, the double-precision reference). Partners: host/vgg/network.cpp,
// docs/lpips.md.
#pragma once

#include <vector>

namespace handsplat::vgg {

// Output channels of each 3x3 convolution, grouped in blocks. A 2x2/2 max-pool precedes every block
// but the first; LPIPS taps the ReLU output at the end of each block.
struct VggConfig {
  int in_channels = 3;
  std::vector<std::vector<int>> blocks;  // [block][convolution] output channels

  static VggConfig vgg16();  // {{64,64},{128,128},{256,256,256},{512,512,512},{512,512,512}}
  int conv_count() const;
  void validate() const;  // throws std::invalid_argument on empty blocks or non-positive widths
};

struct ConvParams {
  int cin = 0, cout = 0;
  std::vector<float> weight;  // [cout, cin, 3, 3] (torch layout)
  std::vector<float> bias;    // [cout]
};

struct LpipsWeights {
  VggConfig config;
  std::vector<ConvParams> convs;         // conv_count() in block order
  std::vector<std::vector<float>> lins;  // [blocks][C of the block's tap], non-negative
  void validate() const;                 // sizes consistent with config, finite, lins >= 0
};

// LPIPS ScalingLayer applied after mapping [0,1] to [-1,1]: x' = (2x - 1 - shift_c) / scale_c.
inline constexpr double kLpipsShift[3] = {-0.030, -0.088, -0.188};
inline constexpr double kLpipsScale[3] = {0.458, 0.448, 0.450};
inline constexpr double kLpipsEps = 1e-10;  // in the channel norm: x / (sqrt(sum x^2) + eps)

}  // namespace handsplat::vgg
