// L_LBS: squared error of each Gaussian's 16 skinning weights against their targets, one Gaussian
// (one float16) per work-item; per-Gaussian sums go to the deterministic reduction and the scaled
// derivative 2(w − t)·scale is added into the gradient. Partners: host/ops/loss/lbs_loss.cpp,
// host/ref/loss/losses.cpp (reference), tests/ops/test_loss_lbs.cpp.
#include "common/defs.clh"
#include "common/lane_sum.clh"

__kernel void lbs_loss(const uint n,
                       const float scale,              // λ / (16 n): the mean's weight
                       __global const float* weights,  // [n, 16]
                       __global const float* targets,  // [n, 16]
                       __global float* sq,             // [n] out: Σ_j (w − t)²
                       __global float* grad) {         // [n, 16] accumulated
  const uint i = get_global_id(0);
  if (i >= n) return;
  const float16 d = vload16(i, weights) - vload16(i, targets);
  const float16 d2 = d * d;
  sq[i] = lane_sum16(d2);
  vstore16(mad((float16)(2.0f * scale), d, vload16(i, grad)), i, grad);
}
