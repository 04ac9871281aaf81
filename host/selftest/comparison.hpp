// Folds device-versus-reference comparisons into one CheckResult row: the largest error, the
// value that came closest to its bound (and that bound as a formula), non-finite values. The
// bounds are those of handsplat/ref/tolerances.hpp, applied exactly as the kernel tests apply them.
#pragma once

#include <span>
#include <string>
#include <vector>

#include "handsplat/cl/opencl.hpp"
#include "handsplat/ref/tolerances.hpp"
#include "handsplat/selftest/selftest.hpp"

namespace handsplat::selftest {

class Comparison {
 public:
  // inject: add 1 to the first device value compared (Options::inject_error).
  Comparison(CheckResult& row, bool inject) : row_(row), inject_(inject) {}

  // |got − want| <= t.atol + t.rtol·|want| for every i with skip empty or skip[i] == 0.
  void elementwise(std::span<const float> got, std::span<const double> want, ref::tol::Elementwise t,
                   const std::string& what, std::span<const char> skip = {});
  // |got − want| <= t.atol_rel·max|want| + t.rtol·|want| (+1e-12 as the tests add).
  void scaled_to_max(std::span<const float> got, std::span<const double> want, ref::tol::ScaledToMax t,
                     const std::string& what);
  // One scalar within an absolute bound, described by `bound_formula`.
  void scalar(double got, double want, double bound, const std::string& what, const std::string& bound_formula);
  // Bit-exact integers (tile sort).
  void exact(std::span<const cl_uint> got, std::span<const cl_uint> want, const std::string& what);

 private:
  void one(double got, double want, double bound, const std::string& what, const std::string& formula);
  CheckResult& row_;
  bool inject_;
};

// to double, for the references.
std::vector<double> to_double(std::span<const float> v);

}  // namespace handsplat::selftest
