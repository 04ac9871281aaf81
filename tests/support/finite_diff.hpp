// Central finite differences for the gradient checks: one difference along an input that a function
// reads in place, the numerical gradient of a scalar function of a vector and the Jacobian of a
// vector function of an Eigen vector, and the comparison of a gradient with them entry by entry,
// |got − fd| <= atol + rtol·|fd|, reporting the first few mismatches by name and index. The step and
// bounds stay with each caller, beside the reason for them (truncation h²·f''' against rounding ε·|f|/h).
#pragma once

#include <gtest/gtest.h>

#include <Eigen/Core>
#include <cmath>
#include <functional>
#include <string>
#include <type_traits>
#include <vector>

namespace handsplat::test {

// (f() − f()) / 2h, evaluated with x moved to x + h and then to x − h, and x restored: a central
// difference along one input that f reads where it lies (an entry of a vector, a field of a
// struct). f returns a double or an Eigen matrix by value (not an expression of temporaries).
template <class Fn>
auto central_difference(const Fn& f, double& x, double h) {
  using Result = std::decay_t<decltype(f())>;
  const double keep = x;
  x = keep + h;
  const Result fp = f();
  x = keep - h;
  const Result fm = f();
  x = keep;
  return Result((fp - fm) / (2 * h));
}

using ScalarFn = std::function<double(const std::vector<double>&)>;

// (f(x + h e_i) − f(x − h e_i)) / 2h for every i.
inline std::vector<double> numeric_gradient(const ScalarFn& f, std::vector<double> x, double h) {
  std::vector<double> g(x.size());
  for (size_t i = 0; i < x.size(); ++i) g[i] = central_difference([&] { return f(x); }, x[i], h);
  return g;
}

// The Jacobian of f (an Eigen vector of inputs to an Eigen vector of outputs) by central
// differences: column i is (f(x + h e_i) − f(x − h e_i)) / 2h.
template <class Fn, class Vector>
Eigen::MatrixXd numeric_jacobian(const Fn& f, Vector x, double h) {
  Eigen::MatrixXd jacobian;
  for (Eigen::Index i = 0; i < x.size(); ++i) {
    const Eigen::VectorXd column = central_difference([&] { return Eigen::VectorXd(f(x)); }, x[i], h);
    if (i == 0) jacobian.resize(column.size(), x.size());
    jacobian.col(i) = column;
  }
  return jacobian;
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
