// The host-side scheduler of stage 1: one job per agent, each with its own in-order command queue and
// host thread, all running concurrently (or one after another when config.parallel is false). With
// config.fission and a device that can be partitioned, the jobs are spread over sub-devices; otherwise
// they share the main context's device. A failing job, or Ctrl-C, stops the others at their next
// iteration (each saves its checkpoint), then the first failure (else the interruption) is rethrown.
// Partners: host/train/scheduler.cpp, host/train/reconstruct.cpp.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "handsplat/cl/context.hpp"
#include "handsplat/train/single_stage.hpp"

namespace handsplat::train {

struct SchedulerReport {
  std::vector<StageResult> jobs;     // in the order of the specs
  std::vector<std::string> devices;  // where each job ran ("P:D name", "+ sub-device i")
  double seconds = 0.0;              // wall time of the whole stage
};

// checkpoint_of(spec) names each job's checkpoint file.
SchedulerReport run_single_jobs(ocl::Context& main, const std::vector<AgentSpec>& specs, const RunShared& shared,
                                const std::vector<std::filesystem::path>& checkpoints, bool resume);

}  // namespace handsplat::train
