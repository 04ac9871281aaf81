// Host Adam steps of the per-frame parameters: dense, lazy per row, and the shared offset
// (include/handsplat/train/frame_optimizer.hpp).
#include "handsplat/train/frame_optimizer.hpp"

#include <fmt/format.h>

#include <cmath>
#include <stdexcept>

namespace handsplat::train {

void dense_adam_step(std::vector<double>& params, const std::vector<double>& grads, HostAdamState& state, double lr) {
  if (grads.size() != params.size())
    throw std::invalid_argument(
        fmt::format("dense_adam_step: {} gradients for {} parameters", grads.size(), params.size()));
  constexpr double b1 = 0.9, b2 = 0.999, eps = 1e-15;
  state.m.resize(params.size(), 0.0);
  state.v.resize(params.size(), 0.0);
  const int t = ++state.step;
  const double bc1 = 1.0 - std::pow(b1, t), bc2 = 1.0 - std::pow(b2, t);
  for (size_t i = 0; i < params.size(); ++i) {
    state.m[i] = b1 * state.m[i] + (1 - b1) * grads[i];
    state.v[i] = b2 * state.v[i] + (1 - b2) * grads[i] * grads[i];
    params[i] -= lr / bc1 * state.m[i] / (std::sqrt(state.v[i]) / std::sqrt(bc2) + eps);
  }
}

void lazy_row_adam_step(std::vector<double>& values, const std::vector<double>& grads, int width, HostAdamState& state,
                        std::vector<int>& row_steps, double lr) {
  if (width < 1 || values.size() % static_cast<size_t>(width) != 0 || grads.size() != values.size() ||
      state.m.size() != values.size() || state.v.size() != values.size())
    throw std::invalid_argument(fmt::format("lazy_row_adam_step: {} values of width {}, {} gradients, state {}/{}",
                                            values.size(), width, grads.size(), state.m.size(), state.v.size()));
  constexpr double b1 = 0.9, b2 = 0.999, eps = 1e-15;
  const size_t rows = values.size() / static_cast<size_t>(width);
  row_steps.resize(rows, 0);
  for (size_t r = 0; r < rows; ++r) {
    const size_t o = r * static_cast<size_t>(width);
    bool visited = false;
    for (int c = 0; c < width && !visited; ++c) visited = grads[o + c] != 0.0;
    if (!visited) continue;
    const int t = ++row_steps[r];
    const double bc1 = 1.0 - std::pow(b1, t), bc2 = 1.0 - std::pow(b2, t);
    for (int c = 0; c < width; ++c) {
      const size_t i = o + c;
      state.m[i] = b1 * state.m[i] + (1 - b1) * grads[i];
      state.v[i] = b2 * state.v[i] + (1 - b2) * grads[i] * grads[i];
      values[i] -= lr / bc1 * state.m[i] / (std::sqrt(state.v[i]) / std::sqrt(bc2) + eps);
    }
  }
}

void shared_offset_adam_step(std::vector<double>& values, const std::vector<double>& grads, int width,
                             HostAdamState& state, double lr, const std::vector<double>* offset_grad) {
  if (width < 1 || values.size() % static_cast<size_t>(width) != 0 || grads.size() != values.size() ||
      state.m.size() != static_cast<size_t>(width) || state.v.size() != static_cast<size_t>(width) ||
      (offset_grad && offset_grad->size() != static_cast<size_t>(width)))
    throw std::invalid_argument(fmt::format(
        "shared_offset_adam_step: {} values of width {}, {} gradients, state {}/{}, offset gradient {}", values.size(),
        width, grads.size(), state.m.size(), state.v.size(), offset_grad ? offset_grad->size() : 0));
  const size_t rows = values.size() / static_cast<size_t>(width);
  std::vector<double> g(static_cast<size_t>(width), 0.0), offset(static_cast<size_t>(width), 0.0);
  for (size_t r = 0; r < rows; ++r)
    for (int c = 0; c < width; ++c) g[static_cast<size_t>(c)] += grads[r * static_cast<size_t>(width) + c];
  if (offset_grad)
    for (int c = 0; c < width; ++c) g[static_cast<size_t>(c)] += (*offset_grad)[static_cast<size_t>(c)];
  dense_adam_step(offset, g, state, lr);
  for (size_t r = 0; r < rows; ++r)
    for (int c = 0; c < width; ++c) values[r * static_cast<size_t>(width) + c] += offset[static_cast<size_t>(c)];
}

double shared_offset_prior(const std::vector<double>& values, const std::vector<double>& initial, int width,
                           const std::vector<int>& columns, double weight, std::vector<double>& offset_grad) {
  if (width < 1 || values.size() % static_cast<size_t>(width) != 0 || values.empty() ||
      initial.size() != values.size() || offset_grad.size() != static_cast<size_t>(width))
    throw std::invalid_argument(
        fmt::format("shared_offset_prior: {} values of width {}, {} initial, offset gradient {}", values.size(), width,
                    initial.size(), offset_grad.size()));
  const size_t rows = values.size() / static_cast<size_t>(width);
  double value = 0;
  for (const int c : columns) {
    if (c < 0 || c >= width)
      throw std::invalid_argument(fmt::format("shared_offset_prior: column {} outside 0..{}", c, width - 1));
    double d = 0;
    for (size_t r = 0; r < rows; ++r) d += values[r * width + c] - initial[r * width + c];
    d /= static_cast<double>(rows);
    value += 0.5 * weight * d * d;
    offset_grad[static_cast<size_t>(c)] += weight * d;
  }
  return value;
}

}  // namespace handsplat::train
