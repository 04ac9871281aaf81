// The masked SSIM loss on the device (seed paper eq. 4, λ1 = 0.2): value 1 − mean SSIM over the
// agent's mask, gradient added into a shared gradient image. Separable 11-tap Gaussian window
// (σ = 1.5), zero padding, C1 = 0.01², C2 = 0.03² (images in [0, 1]). See docs/losses.md.
// Partners: kernels/loss/ssim.cl, host/ref/loss/losses.cpp (reference), tests/ops/test_loss_ssim.cpp.
#pragma once

#include "handsplat/cl/buffer.hpp"
#include "handsplat/ops/optim/reduce.hpp"

namespace handsplat::ops {

struct SsimOptions {
  double c1 = 0.01 * 0.01;
  double c2 = 0.03 * 0.03;
  double sigma = 1.5;  // the window is always 11 taps
};

// One per host thread; scratch buffers grow to the largest image seen and are reused.
class SsimLoss {
 public:
  explicit SsimLoss(ocl::Context& ctx, const SsimOptions& options = {});

  // Returns L = 1 − Σ_p m(p) · mean_c SSIM_c(p) / Σ_p m(p) (unweighted, read back: one blocking read
  // for Σm and one for the sum) and adds weight · dL/dpred into grad. Empty mask: returns 0 and
  // leaves grad untouched. pred, gt, grad: [C, H, W]; mask: [H, W].
  double forward_backward(ocl::Queue& q, const ocl::DeviceBuffer<float>& pred, const ocl::DeviceBuffer<float>& gt,
                          const ocl::DeviceBuffer<float>& mask, int channels, int height, int width, float weight,
                          ocl::DeviceBuffer<float>& grad);

 private:
  ocl::Context& ctx_;
  SsimOptions options_;
  DeviceSum sum_;
  ocl::Kernel products_, blur_h_, blur_v_, map_, grad_;
  ocl::DeviceBuffer<float> window_;  // [11] normalised Gaussian taps
  ocl::DeviceBuffer<float> stack_;   // [5, C, H, W] x, y, x², y², xy, then their window means
  ocl::DeviceBuffer<float> tmp_;     // [5, C, H, W] the separable blur's horizontal pass
  ocl::DeviceBuffer<float> val_;     // [C, H, W] m · SSIM per pixel, summed by sum_
  ocl::DeviceBuffer<float> coef_;    // [3, C, H, W] the gradient's coefficients a, b, c (blurred in place)
};

}  // namespace handsplat::ops
