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

namespace handsplat::train {

// Moments and step count of a host Adam over a vector of doubles (the per-frame track, the joint
// stage's pose columns): small enough that a device round trip would cost more than the step.
struct HostAdamState {
  std::vector<double> m, v;  // sized like the parameters
  int step = 0;              // steps taken so far
};

// One dense step, PyTorch's bias-corrected form as kernels/optim/adam.cl takes it on the device:
// t = step + 1, m ← β1 m + (1 − β1) g, v ← β2 v + (1 − β2) g², p ← p − lr/(1 − β1^t) · m / (√v / √(1 − β2^t) + ε),
// β1 0.9, β2 0.999, ε 1e-15. tests/train/test_frame_optimizer.cpp holds it to ref::adam_step.
void dense_adam_step(std::vector<double>& params, const std::vector<double>& grads, HostAdamState& state, double lr);

// values, grads: [rows, width]; state.m, state.v sized like values; row_steps grows to rows (zeros).
// A row is visited when any of its gradients is non-zero. β1, β2 and ε as dense_adam_step.
void lazy_row_adam_step(std::vector<double>& values, const std::vector<double>& grads, int width, HostAdamState& state,
                        std::vector<int>& row_steps, double lr);

// The shared correction s of a track whose rows are r_t + s: dL/ds is the sum of the rows' gradients
// (plus offset_grad, [width], when given: terms on s itself), one Adam step (state sized `width`) gives
// Δs, and Δs is added to every row, so `values` stays the effective per-frame parameters that everything
// downstream reads.
void shared_offset_adam_step(std::vector<double>& values, const std::vector<double>& grads, int width,
                             HostAdamState& state, double lr, const std::vector<double>* offset_grad = nullptr);

// A prior on the sequence-wide correction: (w/2)·Σ_{c ∈ columns} d̄_c², where d̄_c is the mean over the
// rows of values − initial (both [rows, width]). Adam's steps are ~lr whatever the gradient's size, so
// without it a column the frames barely constrain (an occluded thumb) drifts at the shared rate; with it
// such a column settles where its small image gradient meets w·d̄, while a misfit the frames see clearly
// still moves. Returns the value and adds its gradient with respect to s, w·d̄_c, to offset_grad[c].
double shared_offset_prior(const std::vector<double>& values, const std::vector<double>& initial, int width,
                           const std::vector<int>& columns, double weight, std::vector<double>& offset_grad);

}  // namespace handsplat::train
