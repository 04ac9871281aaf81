// Comparison: the per-value bookkeeping behind a selftest row (see comparison.hpp).
#include "comparison.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace handsplat::selftest {

std::vector<double> to_double(std::span<const float> v) { return {v.begin(), v.end()}; }

void Comparison::one(double got, double want, double bound, const std::string& what, const std::string& formula) {
  if (inject_) {
    got += 1.0;
    inject_ = false;
  }
  ++row_.compared;
  if (!std::isfinite(got)) {
    if (row_.pass) row_.error = fmt::format("{} is {} (want {})", what, got, want);
    row_.pass = false;
    row_.worst_ratio = INFINITY;
    row_.max_error = INFINITY;
    row_.tolerance = formula;
    return;
  }
  const double err = std::abs(got - want);
  row_.max_error = std::max(row_.max_error, err);
  const double ratio = bound > 0 ? err / bound : (err > 0 ? INFINITY : 0.0);
  if (ratio > row_.worst_ratio || row_.tolerance.empty()) {
    row_.worst_ratio = std::max(row_.worst_ratio, ratio);
    row_.tolerance = formula;
  }
  if (err > bound) {
    if (row_.pass) row_.error = fmt::format("{}: got {:.9g}, want {:.9g}, bound {:.3g}", what, got, want, bound);
    row_.pass = false;
  }
}

void Comparison::elementwise(std::span<const float> got, std::span<const double> want, ref::tol::Elementwise t,
                             const std::string& what, std::span<const char> skip) {
  if (got.size() != want.size())
    throw std::logic_error(fmt::format("{}: device has {} values, reference {}", what, got.size(), want.size()));
  const std::string formula = fmt::format("{:g} + {:g}·|ref| ({})", t.atol, t.rtol, what);
  for (size_t i = 0; i < got.size(); ++i) {
    if (!skip.empty() && skip[i]) continue;
    one(got[i], want[i], t.atol + t.rtol * std::abs(want[i]), fmt::format("{}[{}]", what, i), formula);
  }
}

void Comparison::scaled_to_max(std::span<const float> got, std::span<const double> want, ref::tol::ScaledToMax t,
                               const std::string& what) {
  if (got.size() != want.size())
    throw std::logic_error(fmt::format("{}: device has {} values, reference {}", what, got.size(), want.size()));
  double scale = 0;
  for (double w : want) scale = std::max(scale, std::abs(w));
  const std::string formula = fmt::format("{:g}·max|ref| + {:g}·|ref| ({})", t.atol_rel, t.rtol, what);
  for (size_t i = 0; i < got.size(); ++i)
    one(got[i], want[i], t.atol_rel * scale + t.rtol * std::abs(want[i]) + 1e-12, fmt::format("{}[{}]", what, i),
        formula);
}

void Comparison::scalar(double got, double want, double bound, const std::string& what, const std::string& formula) {
  one(got, want, bound, what, fmt::format("{} ({})", formula, what));
}

void Comparison::exact(std::span<const cl_uint> got, std::span<const cl_uint> want, const std::string& what) {
  if (got.size() != want.size())
    throw std::logic_error(fmt::format("{}: device has {} values, reference {}", what, got.size(), want.size()));
  const std::string formula = fmt::format("exact ({})", what);
  for (size_t i = 0; i < got.size(); ++i)
    one(static_cast<double>(got[i]), static_cast<double>(want[i]), 0.0, fmt::format("{}[{}]", what, i), formula);
}

}  // namespace handsplat::selftest
