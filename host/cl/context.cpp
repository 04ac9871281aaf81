// Context creation and the two-level program cache (in memory per context, on disk per machine).
#include "handsplat/cl/context.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>

#include "handsplat/cl/binary_cache.hpp"
#include "handsplat/cl/error.hpp"
#include "handsplat/cl/kernel_source.hpp"
#include "handsplat/cl/queue.hpp"

namespace handsplat::ocl {

Context::Context(const ContextOptions& options) : Context(select_device(options.device), options) {}

Context::Context(DeviceHandle device, const ContextOptions& options) : device_(std::move(device)) {
  if (options.max_local_mem_bytes > 0)
    device_.info.local_mem_bytes = std::min(device_.info.local_mem_bytes, options.max_local_mem_bytes);
  guarded([&] { context_ = cl::Context(device_.device); });
  if (options.disk_cache) cache_dir_ = options.cache_dir ? options.cache_dir : default_cache_dir();
}

Queue Context::make_queue(Profiler* profiler) const { return Queue(context_, device_.device, profiler); }

cl::Program Context::program(const std::string& file, const std::string& options) {
  {
    std::lock_guard lock(mutex_);
    if (auto it = programs_.find(file + '\x1f' + options); it != programs_.end()) return it->second;
  }
  return build(file, kernel_source(file), options);
}

cl::Program Context::program_from_source(const std::string& name, const std::string& source,
                                         const std::string& options) {
  return build(name, inline_includes(name, source), options);
}

ProgramStats Context::stats() const {
  std::lock_guard lock(mutex_);
  return stats_;
}

cl::Program Context::build(const std::string& name, const std::string& source, const std::string& options) {
  // Oclgrind 21.10 crashes on vector shuffles; kernels/common/lane_sum.clh keeps a shuffle-free form for it.
  const std::string full_options =
      "-cl-std=CL1.2 " + options + (device_.info.platform_name == "Oclgrind" ? " -DHANDSPLAT_LANE_SUM_PRIVATE" : "");
  const std::string memo_key = name + '\x1f' + options;
  // Holding the lock while compiling keeps two threads from compiling the same program twice;
  // programs are built at start-up, so the serialisation costs nothing in steady state.
  std::lock_guard lock(mutex_);
  if (auto it = programs_.find(memo_key); it != programs_.end()) return it->second;
  const auto t0 = std::chrono::steady_clock::now();
  const auto& info = device_.info;
  std::optional<BinaryCache> cache;
  std::string key, identity;
  if (cache_dir_) {
    cache.emplace(*cache_dir_);
    const std::string platform = info.platform_name + " " + info.platform_version;
    key = BinaryCache::make_key(info.name, info.driver_version, platform, full_options, source);
    identity = BinaryCache::identity(info.name, info.driver_version, platform);
  }
  cl::Program program;
  bool from_disk = false;
  if (cache) {
    bool foreign = false;
    auto binary = cache->load(key, identity, &foreign);
    if (foreign) stats_.discarded_foreign += 1;
    if (binary) {
      try {
        cl::Program::Binaries bins{*binary};
        std::vector<cl_int> status;
        program = cl::Program(context_, {device_.device}, bins, &status);
        program.build({device_.device}, full_options.c_str());
        from_disk = true;
      } catch (const cl::Error&) {
        // A binary the driver rejects (truncated, other driver build) is discarded and rebuilt.
        cache->remove(key);
        stats_.discarded_corrupt += 1;
      }
    }
  }
  if (!from_disk) {
    try {
      program = cl::Program(context_, source);
      program.build({device_.device}, full_options.c_str());
    } catch (const cl::Error& e) {
      if (e.err() == CL_BUILD_PROGRAM_FAILURE || e.err() == CL_INVALID_BUILD_OPTIONS ||
          e.err() == CL_COMPILE_PROGRAM_FAILURE) {
        std::string log;
        try {
          log = program.getBuildInfo<CL_PROGRAM_BUILD_LOG>(device_.device);
        } catch (const cl::Error&) {
          log = "(no build log available)";
        }
        throw BuildError(name, e.err(), fmt::format("options: {}\n{}", full_options, log));
      }
      rethrow(e);
    }
    if (cache) {
      guarded([&] {
        const auto binaries = program.getInfo<CL_PROGRAM_BINARIES>();
        if (!binaries.empty()) cache->store(key, identity, binaries.front());
      });
    }
  }
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  stats_.build_ms += ms;
  (from_disk ? stats_.loaded_from_disk : stats_.built_from_source) += 1;
  programs_.emplace(memo_key, program);
  return program;
}

}  // namespace handsplat::ocl
