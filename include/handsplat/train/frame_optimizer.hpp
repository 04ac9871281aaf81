// The per-frame parameters' optimiser step (single.frame_optimizer): dense Adam over the whole
// [T, width] track, as PyTorch steps the released code's per-frame tensors (rows not sampled this
// iteration get zero gradient and still move on their first moment's tail), or lazy Adam, which steps
// only the rows with a gradient, each with its own step count for the bias corrections (PyTorch's
// SparseAdam), so a frame moves by about lr per visit. Beside either, an optional sequence-wide
// correction: one offset shared by every row, which every iteration's frame steps, so an error common
// to all frames (a regressor's bias) moves ~T times as often as a row does. Partners: host/train/frame_optimizer.cpp,
// single_stage.cpp, tests/train/test_frame_optimizer.cpp.
#pragma once

#include <vector>

#include "handsplat/ref/optim/adam.hpp"

namespace handsplat::train {

// values, grads: [rows, width]; state.m, state.v sized like values; row_steps grows to rows (zeros).
// A row is visited when any of its gradients is non-zero. β1 0.9, β2 0.999, ε 1e-15 as ref::adam_step.
void lazy_row_adam_step(std::vector<double>& values, const std::vector<double>& grads, int width,
                        ref::AdamStateD& state, std::vector<int>& row_steps, double lr);

// The shared correction s of a track whose rows are r_t + s: dL/ds is the sum of the rows' gradients,
// one Adam step (state sized `width`) gives Δs, and Δs is added to every row, so `values` stays the
// effective per-frame parameters that everything downstream reads.
void shared_offset_adam_step(std::vector<double>& values, const std::vector<double>& grads, int width,
                             ref::AdamStateD& state, double lr);

}  // namespace handsplat::train
