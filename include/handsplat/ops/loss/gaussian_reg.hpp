// The per-Gaussian regularisers of seed paper eq. 7 on the device, per agent:
//   L_color (λ6 = 0.1) = mean_{i,k} |c_ik − c̄_k|, c̄ the agent's mean colour (differentiated too);
//   L_scale (λ7 = 100) = mean over the n·3 entries of s² (s the scales as given, e.g. activated).
// Sums are two-pass (per-chunk partials on the device, folded in double on the host): deterministic.
// Partners: kernels/loss/gaussian_reg.cl, host/ref/loss/losses.cpp, tests/ops/test_loss_reg.cpp.
#pragma once

#include "handsplat/cl/buffer.hpp"
#include "handsplat/ops/optim/reduce.hpp"

namespace handsplat::ops {

class GaussianReg {
 public:
  explicit GaussianReg(ocl::Context& ctx);

  // colors, grad: [n, channels]. Returns L_color (unweighted); adds weight · dL/dcolors into grad.
  double color_loss(ocl::Queue& q, const ocl::DeviceBuffer<float>& colors, size_t n, int channels, float weight,
                    ocl::DeviceBuffer<float>& grad);
  // scales, grad: [n, 3]. Returns L_scale (unweighted); adds weight · dL/dscales into grad.
  double scale_loss(ocl::Queue& q, const ocl::DeviceBuffer<float>& scales, size_t n, float weight,
                    ocl::DeviceBuffer<float>& grad);

 private:
  ocl::Context& ctx_;
  DeviceSum sum_;
  ocl::Kernel channel_sums_, abs_sums_, color_grad_, axpy_;
  ocl::DeviceBuffer<float> partials_;   // [chunks, C] channel sums, then [chunks, C, 2] |c − c̄| and sign sums
  ocl::DeviceBuffer<float> mean_;       // [C] c̄
  ocl::DeviceBuffer<float> mean_sign_;  // [C] mean over the Gaussians of sign(c − c̄)
};

}  // namespace handsplat::ops
