// `handsplat selftest`: runs the device's kernels (rasterizer forward, backward and tile sort;
// SSIM, mask and LPIPS losses; posing by LBS; Adam) on small generated inputs against the plain C++
// references of host/ref/, with the tolerances the kernel tests use (handsplat/ref/tolerances.hpp),
// and reports one row per kernel. The first thing to run on a new device before trusting a result.
// Partners: host/selftest/*.cpp, host/cli/cmd_selftest.cpp, tests/cli/CMakeLists.txt (cli.selftest*).
#pragma once

#include <string>
#include <vector>

#include "handsplat/cl/context.hpp"

namespace handsplat::selftest {

struct Options {
  bool quick = false;  // the smallest case of each kernel (a few seconds on a 2-core CPU)
  // Test-only: adds 1 to the first device value this check compares, so the tests can prove a
  // wrong result fails the run. Empty: none. Must name a check.
  std::string inject_error;
};

struct CheckResult {
  std::string kernel;      // "raster.forward", ...
  std::string cases;       // what was run, e.g. "300 Gaussians 45x37"
  double max_error = 0;    // largest |device − reference| over every compared value
  std::string tolerance;   // the bound that came closest to failing, as a formula
  double worst_ratio = 0;  // max over values of |device − reference| / bound (<= 1 passes)
  size_t compared = 0;     // values compared
  bool pass = true;        // every value within its bound and finite, and nothing threw
  std::string error;       // the exception's message when the check threw
  double device_ms = 0;    // wall time of the device side (uploads, kernel builds, runs, read-backs)
};

// The names of every check, in the order run() runs them.
std::vector<std::string> check_names();

// Runs every check on ctx's device; a check that throws is a failed row, not an exception.
// Throws std::invalid_argument when options.inject_error names no check.
std::vector<CheckResult> run(ocl::Context& ctx, const Options& options);

// The table the CLI prints: kernel, cases, max error, tolerance, error/bound, pass, time.
std::string format_table(const std::vector<CheckResult>& results);

}  // namespace handsplat::selftest
