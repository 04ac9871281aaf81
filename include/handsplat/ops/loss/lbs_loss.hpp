// L_LBS (seed paper eq. 4, λ3 = 1000): mean squared error over n·16 entries between the predicted
// per-Gaussian skinning weights and their targets, on the device; and the host helper that builds
// the targets from the nearest canonical hand-model vertices (nanoflann k-d tree).
// Partners: kernels/loss/lbs_loss.cl, host/ref/loss/losses.cpp, tests/ops/test_loss_lbs.cpp.
#pragma once

#include <vector>

#include "handsplat/cl/buffer.hpp"
#include "handsplat/models/hand_model.hpp"
#include "handsplat/ops/optim/reduce.hpp"

namespace handsplat::ops {

class LbsLoss {
 public:
  explicit LbsLoss(ocl::Context& ctx);

  // Returns mean (w − t)² (unweighted, read back) and adds weight · d/dw into grad.
  // weights, targets, grad: [n, 16].
  double forward_backward(ocl::Queue& q, const ocl::DeviceBuffer<float>& weights,
                          const ocl::DeviceBuffer<float>& targets, size_t n, float weight,
                          ocl::DeviceBuffer<float>& grad);

 private:
  ocl::Context& ctx_;
  DeviceSum sum_;
  ocl::Kernel loss_;
  ocl::DeviceBuffer<float> sq_;  // [n] Σ_k (w − t)² per Gaussian, summed by sum_
};

struct LbsTargetOptions {
  int k = 8;                       // nearest vertices considered
  double similarity_l1 = 0.5;      // a neighbour joins the average when ‖w_j − w_nearest‖₁ <= this
  bool distance_weighted = false;  // weight each joining neighbour by exp(−‖x − v_j‖²) instead of 1
};

// The released code's targets (bigs/models/__init__.py smpl_lbsweight_top_k): the 6 nearest vertices,
// a neighbour kept where exp(−‖w_j − w_nearest‖₁ / (2·0.1²)) > 0.9, i.e. ‖·‖₁ < 0.02·ln(1/0.9),
// weighted by exp(−squared distance).
LbsTargetOptions released_lbs_target_options();

// Targets [n, 16] for canonical positions [n, 3]: for each position, the k nearest template
// vertices; the mean of the weights of those whose weights are within similarity_l1 (L1) of the
// nearest one's (so a point between two fingers does not blend them). Rows still sum to 1.
std::vector<float> lbs_targets(const models::HandModelData& hand, const std::vector<float>& positions,
                               const LbsTargetOptions& options = {});

}  // namespace handsplat::ops
