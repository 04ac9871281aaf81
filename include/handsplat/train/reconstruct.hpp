// `handsplat reconstruct`: load and check the sequence, build the three agents, run stage 1 (the
// scheduler's parallel per-agent jobs), then stage 2 (the merged joint queue with the contact loss),
// write every output and a run summary with timings, losses, PSNR and the evaluation of the initial
// estimate and of each stage. Partners: host/train/reconstruct.cpp, host/cli/cmd_reconstruct.cpp,
// docs/training.md, tests/train/test_reconstruct.cpp.
#pragma once

#include <atomic>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

#include "handsplat/train/config.hpp"

namespace handsplat::train {

struct ReconstructOptions {
  std::filesystem::path sequence_dir;
  std::filesystem::path out_dir;
  std::filesystem::path models_dir = "data/models";
  std::filesystem::path lpips_dir;  // empty: $HANDSPLAT_LPIPS_WEIGHTS
  TrainConfig config;
  bool resume = false;        // continue from out_dir's checkpoints (config must match the one stored there)
  std::string device;         // see ocl::select_device
  bool quiet = false;         // no progress on stdout (the log file still gets it)
  bool write_outputs = true;  // renders, EXR, meshes, videos (tests switch them off)
  bool evaluate = true;       // metrics when the sequence has ground truth
  const std::atomic<bool>* stop = nullptr;  // Ctrl-C: checkpoint and throw Interrupted
  int stop_after = -1;                      // tests: stop each job after this many iterations
};

// Returns the summary (also written to out_dir/summary.json). Throws Interrupted (run_state.hpp) when
// stopped, after saving checkpoints; std::runtime_error with every problem for bad input, before training.
nlohmann::json reconstruct(const ReconstructOptions& options);

}  // namespace handsplat::train
