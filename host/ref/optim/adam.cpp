// Double-precision Adam (PyTorch's bias-corrected form), the reference of kernels/optim/adam.cl.
// Partners: include/handsplat/ref/optim/adam.hpp, tests/ops/test_optim_adam.cpp.
#include "handsplat/ref/optim/adam.hpp"

#include <cmath>
#include <stdexcept>

namespace handsplat::ref {

void adam_step(std::vector<double>& params, const std::vector<double>& grads, AdamStateD& state, double lr,
               double beta1, double beta2, double eps) {
  if (grads.size() != params.size()) throw std::invalid_argument("ref::adam_step: size mismatch");
  state.m.resize(params.size(), 0.0);
  state.v.resize(params.size(), 0.0);
  const int t = ++state.step;
  const double bc1 = 1.0 - std::pow(beta1, t), bc2 = 1.0 - std::pow(beta2, t);
  for (size_t i = 0; i < params.size(); ++i) {
    state.m[i] = beta1 * state.m[i] + (1 - beta1) * grads[i];
    state.v[i] = beta2 * state.v[i] + (1 - beta2) * grads[i] * grads[i];
    params[i] -= lr / bc1 * state.m[i] / (std::sqrt(state.v[i]) / std::sqrt(bc2) + eps);
  }
}

}  // namespace handsplat::ref
