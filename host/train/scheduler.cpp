// run_single_jobs: threads (at most two at a time on PoCL before 7.0), optional device fission, and
// stop propagation. Jobs share nothing mutable but the thread-safe curve log and progress display, and
// each samples its frames from a counter-based hash, so the result does not depend on the interleaving.
// Partners: include/handsplat/train/scheduler.hpp.
#include "handsplat/train/scheduler.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <exception>
#include <memory>
#include <semaphore>
#include <thread>

#include "handsplat/cl/driver_quirks.hpp"

namespace handsplat::train {

SchedulerReport run_single_jobs(ocl::Context& main, const std::vector<AgentSpec>& specs, const RunShared& shared,
                                const std::vector<std::filesystem::path>& checkpoints, bool resume) {
  const TrainConfig& cfg = *shared.config;
  SchedulerReport report;
  report.jobs.resize(specs.size());
  const auto t0 = std::chrono::steady_clock::now();

  // Contexts: sub-devices when asked and possible, else the main context for every job.
  std::vector<std::unique_ptr<ocl::Context>> sub_contexts;
  if (cfg.fission && cfg.parallel && specs.size() > 1) {
    ocl::DeviceHandle parent{cl::Platform(), main.device(), main.info()};
    parent.platform = cl::Platform(main.device().getInfo<CL_DEVICE_PLATFORM>());
    const int parts = static_cast<int>(std::min<size_t>(specs.size(), main.info().compute_units));
    for (auto& h : ocl::split_device(parent, parts)) {
      ocl::ContextOptions opts;
      opts.cache_dir = main.cache_dir();
      opts.disk_cache = main.cache_dir().has_value();
      sub_contexts.push_back(std::make_unique<ocl::Context>(h, opts));
    }
    if (sub_contexts.empty())
      shared.progress->message(
          fmt::format("note: {} cannot be split into {} sub-devices; the jobs share it", main.info().name, parts));
  }
  auto context_of = [&](size_t i) -> ocl::Context& {
    return sub_contexts.empty() ? main : *sub_contexts[i % sub_contexts.size()];
  };
  for (size_t i = 0; i < specs.size(); ++i)
    report.devices.push_back(sub_contexts.empty()
                                 ? fmt::format("{} {}", main.info().id(), main.info().name)
                                 : fmt::format("{} {} (sub-device {} of {}, {} CUs)", main.info().id(),
                                               main.info().name, i % sub_contexts.size(), sub_contexts.size(),
                                               context_of(i).info().compute_units));
  // Where the driver mishandles one kernel launched from more than two threads at once (PoCL before
  // 7.0, cl/driver_quirks.hpp), at most two jobs run at a time: the results do not depend on the
  // interleaving, and on such a device (a CPU) the kernels of two jobs already fill it.
  const int limit = ocl::max_threads_launching_one_kernel(main.info());
  const size_t slots = limit > 0 ? std::min<size_t>(specs.size(), static_cast<size_t>(limit)) : specs.size();
  if (cfg.parallel && specs.size() > slots)
    shared.progress->message(fmt::format(
        "note: {} (PoCL {}) mishandles a kernel launched from more than {} threads at once; {} jobs run {} at a "
        "time (host/README.md)",
        main.info().name, main.info().driver_version, slots, specs.size(), slots));

  // A job that fails raises this flag so the others checkpoint and stop instead of running on.
  std::atomic<bool> stop{false};
  RunShared local = shared;
  local.stop = &stop;
  std::vector<std::exception_ptr> errors(specs.size());
  std::atomic<bool> failed{false};
  std::thread watcher;
  std::atomic<bool> finished{false};
  if (shared.stop)
    watcher = std::thread([&] {
      while (!finished.load()) {
        if (shared.stop->load()) stop.store(true);
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
      }
    });
  auto run_one = [&](size_t i) {
    try {
      report.jobs[i] = run_single_stage(context_of(i), specs[i], local, checkpoints[i], resume);
    } catch (const Interrupted&) {
      // Ctrl-C reaches every job through the watcher; a job stopped by stop_after stops alone, so
      // each job runs exactly that many iterations whatever the others do.
      errors[i] = std::current_exception();
    } catch (...) {
      errors[i] = std::current_exception();
      failed.store(true);
      stop.store(true);
    }
  };
  if (cfg.parallel) {
    std::counting_semaphore<> free_slots(static_cast<std::ptrdiff_t>(std::max<size_t>(slots, 1)));
    auto run_in_slot = [&](size_t i) {
      free_slots.acquire();
      run_one(i);  // catches everything, so the slot is always given back
      free_slots.release();
    };
    std::vector<std::jthread> threads;  // joined on scope exit, also if starting one of them throws
    for (size_t i = 0; i < specs.size(); ++i) threads.emplace_back(run_in_slot, i);
    for (auto& t : threads) t.join();
  } else {
    // After Ctrl-C the remaining jobs still start: each sees the request at iteration 0, saves its
    // checkpoint and reports the interruption, so no job is skipped silently.
    for (size_t i = 0; i < specs.size() && !failed.load(); ++i) run_one(i);
  }
  finished.store(true);
  if (watcher.joinable()) watcher.join();
  report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  // A real failure outranks the interruptions it caused in the other jobs.
  std::exception_ptr first_interrupt;
  for (auto& e : errors) {
    if (!e) continue;
    try {
      std::rethrow_exception(e);
    } catch (const Interrupted&) {
      if (!first_interrupt) first_interrupt = e;
    } catch (...) {
      throw;
    }
  }
  if (first_interrupt) std::rethrow_exception(first_interrupt);
  return report;
}

}  // namespace handsplat::train
