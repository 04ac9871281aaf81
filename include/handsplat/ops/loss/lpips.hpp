// LPIPS v0.1 with a VGG trunk on the device: forward (loss between a predicted and a target image,
// both [3, H, W] in [0, 1]) and backward (dL/d(pred); the target is constant). The network is frozen.
// Partners: kernels/loss/lpips.cl, ops/nn/layers.hpp (trunk layers), ref/nn/vgg.hpp (reference),
// io/lpips_weights.hpp (weights file), tests/ops/test_loss_lpips.cpp, bench/bench_nn.cpp, docs/lpips.md.
#pragma once

#include <vector>

#include "handsplat/cl/buffer.hpp"
#include "handsplat/ops/nn/layers.hpp"
#include "handsplat/vgg/network.hpp"

namespace handsplat::ops {

// One instance per host thread. Buffers grow to the largest image seen and are reused.
class Lpips {
 public:
  Lpips(ocl::Context& ctx, ocl::Queue& q, const vgg::LpipsWeights& weights, const nn::NnOptions& options = {});

  // Runs the trunk on target ([3, h, w]) and keeps its taps; forward() compares against them, so
  // a target used for several predictions is processed once.
  void set_target(ocl::Queue& q, const ocl::DeviceBuffer<float>& target, int h, int w);
  // Loss against the current target; keeps the activations backward() needs. Waits for the queue.
  double forward(ocl::Queue& q, const ocl::DeviceBuffer<float>& pred);
  double forward(ocl::Queue& q, const ocl::DeviceBuffer<float>& pred, const ocl::DeviceBuffer<float>& target, int h,
                 int w) {
    set_target(q, target, h, w);
    return forward(q, pred);
  }
  // v_pred [3, h, w] = v_loss * dL/d(pred) of the last forward(); added into v_pred when accumulate.
  void backward(ocl::Queue& q, float v_loss, ocl::DeviceBuffer<float>& v_pred, bool accumulate = false);

  // Per-block contributions of the last forward() (sum = its result).
  const std::vector<double>& layer_losses() const { return layer_losses_; }
  const vgg::VggConfig& config() const { return config_; }
  // Multiply-add FLOPs of the trunk on one image of this size (convolutions only).
  static double trunk_flops(const vgg::VggConfig& config, int h, int w);

 private:
  struct Block {  // one VGG block at h x w; c channels out of its last conv
    int h = 0, w = 0, c = 0;
    std::vector<ocl::DeviceBuffer<float>> outs;  // per conv [c_conv, h, w]: ReLU outputs of the prediction
    ocl::DeviceBuffer<float> pooled;             // [c_in, h, w] pool output (input of the block) of the prediction
    ocl::DeviceBuffer<float> target_tap;         // [c, h, w] the target's last ReLU output
    ocl::DeviceBuffer<float> lin;                // [c] the LPIPS linear layer's weights
    ocl::DeviceBuffer<float> partial;            // [groups] the block's distance, per work-group
  };
  // Runs the trunk on an image already mapped by the scaling layer; tap l ends in taps(l).
  void trunk(ocl::Queue& q, const ocl::DeviceBuffer<float>& scaled, bool for_target);
  void plan(int h, int w);

  ocl::Context& ctx_;
  nn::NnLayers layers_;
  vgg::VggConfig config_;
  std::vector<nn::DeviceConv> convs_;
  std::vector<Block> blocks_;
  int h_ = -1, w_ = -1, live_blocks_ = 0;  // blocks with at least one pixel
  bool target_set_ = false, forward_done_ = false;
  ocl::DeviceBuffer<float> fwd_scale_, fwd_shift_, bwd_scale_, zero3_;  // [3] the scaling layer, per channel
  ocl::DeviceBuffer<float> scaled_;                                     // [3, h, w] the scaled input image
  ocl::DeviceBuffer<float> scratch_a_, scratch_b_;  // [c, h, w] of any block: the target's activations in turn
  ocl::DeviceBuffer<float> grad_a_, grad_b_;        // [c, h, w] of any block: the backward pass's gradients in turn
  ocl::Kernel layer_fwd_, layer_bwd_;
  std::vector<double> layer_losses_;
};

}  // namespace handsplat::ops
