// Per-term loss values of one iteration, for logging and for the optimiser's NaN/Inf guard: each
// term keeps its unweighted value and its weight. Partners: host/ops/loss/loss_report.cpp,
// include/handsplat/ops/optim/adam.hpp (checks it before a step), docs/losses.md.
#pragma once

#include <string>
#include <vector>

namespace handsplat::ops {

struct LossTerm {
  std::string name;     // e.g. "ssim/left", "mask/object", "lbs/right", "contact"
  double value = 0.0;   // unweighted
  double weight = 1.0;  // λ
  double weighted() const { return value * weight; }
};

struct LossReport {
  int iteration = 0;
  std::vector<LossTerm> terms;

  void add(std::string name, double value, double weight = 1.0);
  double total() const;                                 // Σ weight · value
  const LossTerm* find(const std::string& name) const;  // null when absent
  // "iter 120: total 0.4127 | ssim/left 0.1021 (x0.2) | ..." on one line.
  std::string format() const;
  // Throws std::runtime_error "loss term 'mask/left' is nan at iteration 120" for the first
  // non-finite value or weighted value.
  void check_finite() const;
};

}  // namespace handsplat::ops
