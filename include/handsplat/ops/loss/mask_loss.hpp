// The mask loss of seed paper eq. 5 on the device:
//   L = w_in · n_in · Σ_{c,p} m(p)·|pred − gt|   (or (pred − gt)²)   +   w_bg · n_bg · Σ_{c,p} (1 − u(p))·|pred − b_c|,
// m the agent's mask, u the union of every agent's mask (the ablation of the paper: with m alone
// self-occlusion destroys the Gaussians), b the colour the render was composited over. By default
// n_in = n_bg = 1/(C·H·W) (means over the image) and b = 0; the released code divides by the
// mask's and the background's pixel counts instead (MaskTermScales). Default weights are the
// released code's: in-mask L1 of weight 1.3, background weight 10. See docs/losses.md.
// Partners: kernels/loss/mask_loss.cl, host/ref/loss/losses.cpp, tests/ops/test_loss_mask.cpp.
#pragma once

#include "handsplat/cl/buffer.hpp"
#include "handsplat/ops/optim/reduce.hpp"

namespace handsplat::ops {

enum class MaskNorm { kL1, kL2 };

struct MaskLossOptions {
  MaskNorm norm = MaskNorm::kL1;
  float in_mask_weight = 1.3f;     // λ4
  float background_weight = 10.f;  // λ5
};

struct MaskLossValue {
  double in_mask = 0.0, background = 0.0;  // unweighted, normalised terms (n_in Σ…, n_bg Σ…)
  double total = 0.0;                      // w_in · in_mask + w_bg · background
};

// Weights, normalisers and background of one evaluation (the options' weights, 1/(C·H·W), black by default).
struct MaskTermScales {
  double in_weight = 1.3, background_weight = 10.0;
  double in_norm = 0.0, background_norm = 0.0;  // n_in, n_bg; 0 = 1/(C·H·W)
  float background[3] = {0.f, 0.f, 0.f};        // b per channel (channels past the third take b[2])
};

class MaskLoss {
 public:
  explicit MaskLoss(ocl::Context& ctx, const MaskLossOptions& options = {});
  const MaskLossOptions& options() const { return options_; }

  // Adds dL/dpred (weights included) into grad; returns the terms (read back, blocking).
  // pred, gt, grad: [C, H, W]; mask, union_mask: [H, W].
  MaskLossValue forward_backward(ocl::Queue& q, const ocl::DeviceBuffer<float>& pred,
                                 const ocl::DeviceBuffer<float>& gt, const ocl::DeviceBuffer<float>& mask,
                                 const ocl::DeviceBuffer<float>& union_mask, int channels, int height, int width,
                                 ocl::DeviceBuffer<float>& grad);

  // The same with explicit weights, normalisers and background (the options' norm still applies).
  MaskLossValue forward_backward(ocl::Queue& q, const ocl::DeviceBuffer<float>& pred,
                                 const ocl::DeviceBuffer<float>& gt, const ocl::DeviceBuffer<float>& mask,
                                 const ocl::DeviceBuffer<float>& union_mask, int channels, int height, int width,
                                 const MaskTermScales& scales, ocl::DeviceBuffer<float>& grad);

  // out = m·x + (1 − m)·b (out resized to [C, H, W]), and its vjp v_x += m·v_out.
  void composite(ocl::Queue& q, const ocl::DeviceBuffer<float>& x, const ocl::DeviceBuffer<float>& mask,
                 const float background[3], int channels, int height, int width, ocl::DeviceBuffer<float>& out);
  void composite_vjp(ocl::Queue& q, const ocl::DeviceBuffer<float>& v_out, const ocl::DeviceBuffer<float>& mask,
                     int channels, int height, int width, ocl::DeviceBuffer<float>& v_x);

  // union_mask[p] = max_k masks[k, p]; masks: [agents, H, W], union_mask resized to [H, W].
  void mask_union(ocl::Queue& q, const ocl::DeviceBuffer<float>& masks, int agents, int height, int width,
                  ocl::DeviceBuffer<float>& union_mask);

 private:
  ocl::Context& ctx_;
  MaskLossOptions options_;
  DeviceSum sum_;
  ocl::Kernel loss_, union_, composite_, composite_vjp_;
  ocl::DeviceBuffer<float> terms_;  // [2, C, H, W] per-entry in-mask and background terms, summed by sum_
};

}  // namespace handsplat::ops
