// Double-precision Adam step (PyTorch's formulation, bias-corrected), the reference of
// kernels/optim/adam.cl. Partners: host/ops/optim/adam.cpp, tests/ops/test_optim_adam.cpp.
#pragma once

#include <vector>

namespace handsplat::ref {

struct AdamStateD {
  std::vector<double> m, v;
  int step = 0;  // steps taken so far
};

// One step with learning rate lr: t = step + 1, m ← β1 m + (1 − β1) g, v ← β2 v + (1 − β2) g²,
// p ← p − lr/(1 − β1^t) · m / (√v / √(1 − β2^t) + eps).
void adam_step(std::vector<double>& params, const std::vector<double>& grads, AdamStateD& state, double lr,
               double beta1 = 0.9, double beta2 = 0.999, double eps = 1e-15);

}  // namespace handsplat::ref
