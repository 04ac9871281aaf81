// Event-profiling aggregation; see include/handsplat/cl/profiler.hpp.
#include "handsplat/cl/profiler.hpp"

#include <fmt/format.h>

#include <algorithm>

#include "handsplat/cl/error.hpp"

namespace handsplat::ocl {

void Profiler::record(const std::string& name, const cl::Event& event) {
  std::lock_guard lock(mutex_);
  pending_.emplace_back(name, event);
  // Bound memory on long runs: fold finished events in every few thousand launches.
  if (pending_.size() >= 4096) drain_locked();
}

void Profiler::drain_locked() {
  guarded([&] {
    for (auto& [name, ev] : pending_) {
      ev.wait();
      const cl_ulong start = ev.getProfilingInfo<CL_PROFILING_COMMAND_START>();
      const cl_ulong end = ev.getProfilingInfo<CL_PROFILING_COMMAND_END>();
      auto& t = totals_[name];
      t.name = name;
      t.count += 1;
      t.total_ms += static_cast<double>(end - start) * 1e-6;
    }
  });
  pending_.clear();
}

std::vector<KernelTiming> Profiler::collect() {
  std::lock_guard lock(mutex_);
  drain_locked();
  std::vector<KernelTiming> out;
  for (const auto& [_, t] : totals_) out.push_back(t);
  std::sort(out.begin(), out.end(), [](const auto& a, const auto& b) { return a.total_ms > b.total_ms; });
  return out;
}

double Profiler::total_ms(const std::string& prefix) {
  double sum = 0;
  for (const auto& t : collect())
    if (t.name.rfind(prefix, 0) == 0) sum += t.total_ms;
  return sum;
}

std::string Profiler::report() {
  const auto timings = collect();
  double all = 0;
  for (const auto& t : timings) all += t.total_ms;
  std::string s = fmt::format("{:<36} {:>8} {:>12} {:>11} {:>7}\n", "kernel", "count", "total ms", "mean ms", "share");
  for (const auto& t : timings)
    s += fmt::format("{:<36} {:>8} {:>12.3f} {:>11.4f} {:>6.1f}%\n", t.name, t.count, t.total_ms, t.mean_ms(),
                     all > 0 ? 100.0 * t.total_ms / all : 0.0);
  s += fmt::format("{:<36} {:>8} {:>12.3f}\n", "all kernels", "", all);
  return s;
}

void Profiler::clear() {
  std::lock_guard lock(mutex_);
  pending_.clear();
  totals_.clear();
}

}  // namespace handsplat::ocl
