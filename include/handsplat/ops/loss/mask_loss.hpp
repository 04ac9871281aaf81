// The mask loss of seed paper eq. 5 on the device:
//   L = w_in · mean_{c,p} m(p)·|pred − gt|   (or (pred − gt)²)   +   w_bg · mean_{c,p} (1 − u(p))·pred,
// means over all C·H·W elements, m the agent's mask, u the union of every agent's mask (the
// ablation of the paper: with m alone self-occlusion destroys the Gaussians). Defaults are the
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
  double in_mask = 0.0, background = 0.0;  // unweighted means
  double total = 0.0;                      // in_mask_weight · in_mask + background_weight · background
};

class MaskLoss {
 public:
  explicit MaskLoss(ocl::Context& ctx, const MaskLossOptions& options = {});
  const MaskLossOptions& options() const { return options_; }

  // Adds dL/dpred (weights included) into grad; returns the terms (read back, blocking).
  // pred, gt, grad: [C, H, W]; mask, union_mask: [H, W].
  MaskLossValue forward_backward(ocl::Queue& q, const ocl::DeviceBuffer<float>& pred, const ocl::DeviceBuffer<float>& gt,
                                 const ocl::DeviceBuffer<float>& mask, const ocl::DeviceBuffer<float>& union_mask,
                                 int channels, int height, int width, ocl::DeviceBuffer<float>& grad);

  // union_mask[p] = max_k masks[k, p]; masks: [agents, H, W], union_mask resized to [H, W].
  void mask_union(ocl::Queue& q, const ocl::DeviceBuffer<float>& masks, int agents, int height, int width,
                  ocl::DeviceBuffer<float>& union_mask);

 private:
  ocl::Context& ctx_;
  MaskLossOptions options_;
  DeviceSum sum_;
  ocl::Kernel loss_, union_;
  ocl::DeviceBuffer<float> terms_;
};

}  // namespace handsplat::ops
