// Central finite differences for the gradient checks: the numerical gradient of a scalar function of
// a vector, and its comparison with an analytic gradient entry by entry, |got − fd| <= atol + rtol·|fd|,
// reporting the first few mismatches by name and index. The step and bounds stay with each caller,
// beside the reason for them (truncation h²·f''' against rounding ε·|f|/h).
#pragma once

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <string>
#include <vector>

namespace handsplat::test {

using ScalarFn = std::function<double(const std::vector<double>&)>;

// (f(x + h e_i) − f(x − h e_i)) / 2h for every i; x is restored entry by entry.
inline std::vector<double> numeric_gradient(const ScalarFn& f, std::vector<double> x, double h) {
  std::vector<double> g(x.size());
  for (size_t i = 0; i < x.size(); ++i) {
    const double keep = x[i];
    x[i] = keep + h;
    const double fp = f(x);
    x[i] = keep - h;
    const double fm = f(x);
    x[i] = keep;
    g[i] = (fp - fm) / (2 * h);
  }
  return g;
}

struct FdBound {
  double h = 1e-6;     // step
  double atol = 0.0;   // absolute part of the bound
  double rtol = 1e-6;  // relative part, times |fd|
};

// The analytic gradient `got` of f at x against central differences; non-finite entries fail too.
inline void expect_matches_finite_differences(const ScalarFn& f, const std::vector<double>& x,
                                              const std::vector<double>& got, FdBound bound, const std::string& what) {
  ASSERT_EQ(got.size(), x.size()) << what << ": gradient size";
  const std::vector<double> fd = numeric_gradient(f, x, bound.h);
  int reported = 0;
  for (size_t i = 0; i < x.size() && reported < 5; ++i) {
    const double tol = bound.atol + bound.rtol * std::abs(fd[i]);
    if (!std::isfinite(got[i]) || !(std::abs(got[i] - fd[i]) <= tol)) {
      ADD_FAILURE() << what << "[" << i << "]: analytic " << got[i] << ", finite difference " << fd[i] << ", bound "
                    << tol;
      ++reported;
    }
  }
}

}  // namespace handsplat::test
