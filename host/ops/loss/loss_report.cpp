// LossReport: collection, one-line formatting and the finite check of per-term loss values.
// Partners: include/handsplat/ops/loss/loss_report.hpp, host/ops/optim/adam.cpp.
#include "handsplat/ops/loss/loss_report.hpp"

#include <fmt/format.h>

#include <cmath>
#include <stdexcept>

namespace handsplat::ops {

void LossReport::add(std::string name, double value, double weight) {
  terms.push_back({std::move(name), value, weight});
}

double LossReport::total() const {
  double t = 0.0;
  for (const auto& term : terms) t += term.weighted();
  return t;
}

const LossTerm* LossReport::find(const std::string& name) const {
  for (const auto& term : terms)
    if (term.name == name) return &term;
  return nullptr;
}

std::string LossReport::format() const {
  std::string s = fmt::format("iter {}: total {:.6g}", iteration, total());
  for (const auto& t : terms) s += fmt::format(" | {} {:.6g} (x{:g})", t.name, t.value, t.weight);
  return s;
}

void LossReport::check_finite() const {
  for (const auto& t : terms) {
    if (!std::isfinite(t.value))
      throw std::runtime_error(fmt::format("loss term '{}' is {} at iteration {}", t.name, t.value, iteration));
    if (!std::isfinite(t.weighted()))
      throw std::runtime_error(fmt::format("loss term '{}' weighted by {} is {} at iteration {}", t.name, t.weight,
                                           t.weighted(), iteration));
  }
}

}  // namespace handsplat::ops
