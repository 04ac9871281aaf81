// Per-kernel timing from OpenCL profiling events: record every launch by name, then report count,
// total and mean device time. Thread-safe, so the per-agent queues of the scheduler can share one.
#pragma once

#include <map>
#include <mutex>
#include <string>
#include <vector>

#include "handsplat/cl/opencl.hpp"

namespace handsplat::ocl {

struct KernelTiming {
  std::string name;
  size_t count = 0;
  double total_ms = 0.0;
  double mean_ms() const { return count ? total_ms / static_cast<double>(count) : 0.0; }
};

class Profiler {
 public:
  void record(const std::string& name, const cl::Event& event);
  // Waits for the recorded events, folds them into totals and forgets them.
  std::vector<KernelTiming> collect();
  // Sum of device time of kernels whose name starts with prefix (collect() first).
  double total_ms(const std::string& prefix = {});
  std::string report();
  void clear();

 private:
  void drain_locked();
  std::mutex mutex_;
  std::vector<std::pair<std::string, cl::Event>> pending_;  // (kernel name, launch event) not yet collected
  std::map<std::string, KernelTiming> totals_;              // by kernel name
};

}  // namespace handsplat::ocl
