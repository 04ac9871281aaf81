// An OpenCL context on one device with its program cache: each (kernel file, options) pair is
// compiled once per context, and binaries persist on disk (BinaryCache) across processes.
// Thread-safe: the scheduler's per-agent host threads share one Context.
#pragma once

#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>

#include "handsplat/cl/device.hpp"
#include "handsplat/cl/opencl.hpp"

namespace handsplat::ocl {

class Profiler;
class Queue;

struct ContextOptions {
  std::string device;  // see select_device(); empty: HANDSPLAT_DEVICE, then the default rule
  bool disk_cache = true;
  std::optional<std::filesystem::path> cache_dir;  // default: default_cache_dir()
  // Caps the local memory that kernels plan for (info().local_mem_bytes) below what the device
  // reports; 0: the device's. Lets a device with plenty test the shapes chosen for 32 KiB ones.
  cl_ulong max_local_mem_bytes = 0;
};

struct ProgramStats {
  size_t built_from_source = 0;
  size_t loaded_from_disk = 0;
  size_t discarded_corrupt = 0;  // entries the driver rejected
  size_t discarded_foreign = 0;  // entries another device, driver or platform wrote (never shown to the driver)
  double build_ms = 0.0;         // wall time spent compiling or loading
};

class Context {
 public:
  explicit Context(const ContextOptions& options = {});
  Context(DeviceHandle device, const ContextOptions& options);

  const DeviceInfo& info() const { return device_.info; }
  const cl::Context& get() const { return context_; }
  const cl::Device& device() const { return device_.device; }

  // An in-order queue with profiling on; launches are timed into profiler when one is given.
  Queue make_queue(Profiler* profiler = nullptr) const;

  // Embedded kernels/<file>, built with "-cl-std=CL1.2 <options>".
  cl::Program program(const std::string& file, const std::string& options = {});
  // Same, from a given source text (named `name` in build errors); for tests and tools.
  cl::Program program_from_source(const std::string& name, const std::string& source, const std::string& options = {});

  ProgramStats stats() const;
  std::optional<std::filesystem::path> cache_dir() const { return cache_dir_; }

 private:
  cl::Program build(const std::string& name, const std::string& source, const std::string& options);

  DeviceHandle device_;
  cl::Context context_;
  std::optional<std::filesystem::path> cache_dir_;
  mutable std::mutex mutex_;
  std::map<std::string, cl::Program> programs_;  // by "<file or name>\x1f<options>"
  ProgramStats stats_;
};

}  // namespace handsplat::ocl
