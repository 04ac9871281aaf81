// The selftest's runner and table: runs each check of checks.hpp on one queue, turns a throwing
// check into a failed row with its message, and formats the rows for the CLI.
#include "handsplat/selftest/selftest.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <stdexcept>

#include "checks.hpp"

namespace handsplat::selftest {
namespace {

struct Check {
  const char* name;
  void (*run)(CheckContext&);
};

constexpr Check kChecks[] = {
    {"raster.forward", check_raster_forward}, {"raster.backward", check_raster_backward},
    {"raster.tile_sort", check_tile_sort},    {"loss.ssim", check_ssim},
    {"loss.mask", check_mask_loss},           {"loss.lpips", check_lpips},
    {"agent.pose_lbs", check_pose},           {"optim.adam", check_adam},
};

}  // namespace

std::vector<std::string> check_names() {
  std::vector<std::string> names;
  for (const auto& c : kChecks) names.emplace_back(c.name);
  return names;
}

std::vector<CheckResult> run(ocl::Context& ctx, const Options& options) {
  const auto names = check_names();
  if (!options.inject_error.empty() && std::find(names.begin(), names.end(), options.inject_error) == names.end())
    throw std::invalid_argument(
        fmt::format("selftest: no check named '{}' to inject an error into", options.inject_error));
  ocl::Queue queue = ctx.make_queue();
  std::vector<CheckResult> rows;
  for (const auto& check : kChecks) {
    CheckResult row;
    row.kernel = check.name;
    Comparison compare(row, options.inject_error == check.name);
    CheckContext c{ctx, queue, options.quick, row, compare};
    try {
      check.run(c);
      if (row.compared == 0) {
        row.pass = false;
        row.error = "nothing was compared";
      }
    } catch (const std::exception& e) {
      row.pass = false;
      row.error = e.what();
      try {
        queue.finish();  // leave the queue usable for the next check
      } catch (const std::exception&) {
      }
    }
    rows.push_back(std::move(row));
  }
  return rows;
}

std::string format_table(const std::vector<CheckResult>& rows) {
  size_t wk = 6, wc = 5, wt = 9;
  for (const auto& r : rows) {
    wk = std::max(wk, r.kernel.size());
    wc = std::max(wc, r.cases.size());
    wt = std::max(wt, r.tolerance.size());
  }
  std::string out = fmt::format("{:<{}}  {:<{}}  {:>10}  {:<{}}  {:>9}  {:<4}  {:>9}\n", "kernel", wk, "cases", wc,
                                "max error", "tolerance", wt, "error/tol", "pass", "time (ms)");
  int failed = 0;
  for (const auto& r : rows) {
    out += fmt::format("{:<{}}  {:<{}}  {:>10.3g}  {:<{}}  {:>9.3g}  {:<4}  {:>9.1f}\n", r.kernel, wk, r.cases, wc,
                       r.max_error, r.tolerance, wt, r.worst_ratio, r.pass ? "yes" : "NO", r.device_ms);
    if (!r.pass) {
      ++failed;
      out += fmt::format("  {}: {}\n", r.kernel, r.error.empty() ? "a value is outside its bound" : r.error);
    }
  }
  out += failed ? fmt::format("FAILED: {} of {} checks\n", failed, rows.size())
                : fmt::format("all {} checks passed\n", rows.size());
  return out;
}

}  // namespace handsplat::selftest
