// What every training job of one run shares, read-only or thread-safe: the sequence and its targets,
// the configuration, the optional LPIPS weights, the curve log, the progress display, and the stop
// request (Ctrl-C). Plus the frame sampler that makes a run independent of scheduling.
// Partners: host/train/run_state.cpp, host/train/single_stage.cpp, host/train/joint_stage.cpp.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <mutex>
#include <stdexcept>
#include <string>

#include "handsplat/cl/profiler.hpp"
#include "handsplat/io/sequence.hpp"
#include "handsplat/ops/loss/loss_report.hpp"
#include "handsplat/train/config.hpp"
#include "handsplat/train/curves.hpp"
#include "handsplat/train/targets.hpp"
#include "handsplat/vgg/network.hpp"

namespace handsplat::train {

// Thrown by a job that saw the stop request; its checkpoint is saved before.
struct Interrupted : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// Progress lines to stdout and to the run's log file; thread-safe. On a terminal the per-iteration
// lines of the concurrent jobs share one status line rewritten in place; otherwise (pipes, CI) every
// line is printed as it comes.
class Progress {
 public:
  Progress(const std::filesystem::path& log_file, bool quiet = false);
  void message(const std::string& text);  // always printed and logged
  // "[single/right] 120/600 | total 0.412 ssim 0.101 mask 0.222 ... | 8.1 it/s | ETA 0:52"
  void iteration(const std::string& series, int iteration, int total, const ops::LossReport& report, double seconds);

 private:
  std::mutex mutex_;
  std::ofstream log_;
  bool quiet_;
  bool tty_;
  std::map<std::string, std::string> status_;
};

class OcclusionBands;

struct RunShared {
  const io::Sequence* sequence = nullptr;
  const TargetImages* targets = nullptr;
  const TrainConfig* config = nullptr;
  const vgg::LpipsWeights* lpips = nullptr;   // null: the VGG term is off (warned once)
  const OcclusionBands* occlusion = nullptr;  // stage 1's single.occlusion_band; null: off
  CurveLog* curves = nullptr;
  Progress* progress = nullptr;
  const std::atomic<bool>* stop = nullptr;  // Ctrl-C
  int stop_after = -1;  // tests: behave as if Ctrl-C came after this many iterations of a job in this process
  std::chrono::steady_clock::time_point start = std::chrono::steady_clock::now();

  double seconds() const { return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(); }
};

struct StageResult {
  std::string series;                          // "single/right", "joint"
  int iterations = 0;                          // of the stage
  int iterations_run = 0;                      // in this process (fewer after a resume)
  double seconds = 0.0;                        // wall time of this process's iterations
  double first_total = 0.0, last_total = 0.0;  // total loss of the first and last iteration run
  std::vector<ocl::KernelTiming> kernels;      // device time per kernel of this job
};

// The iteration loop both stages share, over [first, iterations): a stop request (Ctrl-C or
// stop_after) calls save(it, false) and throws Interrupted; the first, the last and every log_every-th
// iteration add a curve row and a progress line; every checkpoint_every-th calls save(done, false); the
// end calls save(iterations, true). step(it) runs one iteration. With a profiler its events are
// drained at each log point and its totals end in the result.
StageResult run_stage_loop(const RunShared& shared, const std::string& series, int first, int iterations,
                           ocl::Profiler* profiler, const std::function<ops::LossReport(int)>& step,
                           const std::function<void(int, bool)>& save, const std::filesystem::path& checkpoint);

// The frame of (stage, agent, iteration, slot): a counter-based hash (splitmix64) of the run seed, so
// the choice never depends on which job ran first or on whether the run was resumed.
int sample_frame(uint64_t seed, int stage, int agent, int iteration, int slot, int frames);
// A uniform number in [0, 1) from the same hash (the per-iteration background colour uses slots
// kBackgroundSlot + channel).
double sample_unit(uint64_t seed, int stage, int agent, int iteration, int slot);
inline constexpr int kBackgroundSlot = 1000;
// LPIPS's windows use kLpipsPatchSlot + slot·(1 + 2·kMaxLpipsPatches) + k (train/lpips_patches.hpp).
inline constexpr int kLpipsPatchSlot = 1000000;

}  // namespace handsplat::train
