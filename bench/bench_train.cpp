// Trainer benchmarks (include/handsplat/train/), wall time on the `fast` profile: stage 1 per agent alone,
// the three stage-1 jobs in parallel versus one after another, and stage 2 (joint), at 256² (data/sample)
// and 512² (a synthetic sequence generated once into a temporary folder). HANDSPLAT_BENCH_SMOKE=1 runs two
// iterations at 256² on 8 frames. Partners: host/train/{single_stage,scheduler,joint_stage}.cpp.
#include <fmt/format.h>
#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "bench_support.hpp"
#include "handsplat/eval/prediction.hpp"
#include "handsplat/io/lpips_weights.hpp"
#include "handsplat/io/sequence.hpp"
#include "handsplat/models/synth/generator.hpp"
#include "handsplat/train/agent_model.hpp"
#include "handsplat/train/config.hpp"
#include "handsplat/train/joint_stage.hpp"
#include "handsplat/train/op_options.hpp"
#include "handsplat/train/reconstruct.hpp"
#include "handsplat/train/run_state.hpp"
#include "handsplat/train/scheduler.hpp"
#include "handsplat/train/single_stage.hpp"
#include "handsplat/train/targets.hpp"

namespace handsplat::bench {
namespace {

namespace fs = std::filesystem;
using train::AgentSpec;
using train::TrainConfig;

// Training iterations per timed call. The first iteration of each job is left out of the per-iteration
// figure (see steady_seconds), so two is the least that measures anything.
int single_iterations() { return smoke() ? 2 : 30; }
int joint_iterations() { return smoke() ? 2 : 5; }
constexpr int kSyntheticFrames = 16;

// $HANDSPLAT_SOURCE_DIR, else the current folder when it holds data/, else the tree this file was built
// from (CTest runs bench.smoke.* in the build folder without setting the variable).
fs::path source_dir() {
  if (const char* s = std::getenv("HANDSPLAT_SOURCE_DIR")) return s;
  if (fs::exists(fs::current_path() / "data" / "sample")) return fs::current_path();
  return fs::path(__FILE__).parent_path().parent_path();
}

// Removed at exit: the 512² sequence and every checkpoint the stages write.
struct TempRoot {
  fs::path path = fs::temp_directory_path() / fmt::format("handsplat-bench-train-{}", ::getpid());
  TempRoot() { fs::create_directories(path); }
  ~TempRoot() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
};
const fs::path& temp_root() {
  static TempRoot root;
  return root.path;
}

// PoCL's device memory is host memory, so the process's peak resident set is the device's peak too (plus
// the host side: decoded frames, hand models, pose caches). ru_maxrss is in KiB on Linux and never goes
// down, so each case reports the peak of the process up to its end, not its own footprint alone.
double peak_rss_mib() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<double>(u.ru_maxrss) / 1024.0;
}

fs::path sequence_dir(int size) {
  if (size == 256) return source_dir() / "data" / "sample";
  const fs::path dir = temp_root() / ("synth_" + std::to_string(size));
  if (!fs::exists(dir / "sequence.json")) {
    const fs::path models_dir = source_dir() / "data" / "models";
    const auto right = models::HandModel::load(models_dir / "procedural_right");
    const auto left = models::HandModel::load(models_dir / "procedural_left");
    models::synth::SynthOptions opt;
    opt.frames = kSyntheticFrames;
    opt.width = opt.height = size;
    io::write_sequence(dir, models::synth::generate_synthetic(opt, right, left).sequence);
  }
  return dir;
}

// Everything reconstruct() sets up before stage 1, for one image size; built on first use and kept (the
// pointers inside RunShared and AgentSpec need it to stay put, hence no copies or moves).
struct TrainSetup {
  int size;
  TrainConfig config = train::profile_config("fast");
  io::Sequence sequence;
  eval::HandModels hands;
  std::vector<AgentSpec> specs;
  std::optional<train::TargetImages> targets;
  io::LpipsWeightsLookup lpips;
  train::CurveLog curves;  // log_every = 1: every iteration's wall-clock stamp, which the timings read
  train::Progress progress{fs::path(), true};
  train::RunShared shared;

  explicit TrainSetup(int size_) : size(size_) {
    config.log_every = 1;
    config.checkpoint_every = 1 << 30;  // only the one at the end of each call
    io::SequenceLoadOptions lo;
    lo.count = smoke() ? 8 : -1;  // fewer frames keep the joint stage's full batch short
    lo.load_ground_truth = false;
    sequence = io::load_sequence(sequence_dir(size), lo);
    hands = train::hand_models_for(sequence, source_dir() / "data" / "models");
    specs = train::build_specs(sequence, hands, config);
    targets.emplace(sequence);
    lpips = io::find_lpips_weights();
    shared.sequence = &sequence;
    shared.targets = &*targets;
    shared.config = &config;
    shared.lpips = lpips.weights ? &*lpips.weights : nullptr;
    shared.curves = &curves;
    shared.progress = &progress;
  }
  TrainSetup(const TrainSetup&) = delete;
  TrainSetup& operator=(const TrainSetup&) = delete;

  const AgentSpec& spec(io::Agent which) const {
    for (const auto& s : specs)
      if (s.which == which) return s;
    throw std::runtime_error(std::string("the sequence has no ") + io::agent_name(which));
  }
  int gaussians() const {
    int n = 0;
    for (const auto& s : specs) n += s.init.count;
    return n;
  }
  double pixels() const { return static_cast<double>(sequence.intrinsics.width) * sequence.intrinsics.height; }
  fs::path checkpoint(const std::string& name) const {
    return temp_root() / (std::to_string(size) + "_" + name + ".bin");
  }
};

TrainSetup& setup(int size) {
  static std::map<int, std::unique_ptr<TrainSetup>> setups;
  auto& s = setups[size];
  if (!s) {
    s = std::make_unique<TrainSetup>(size);
    // Warm-up, untimed: kernels built or read from the program cache, PoCL's worker threads started, the
    // process's first large allocations faulted in, so the first timed case is not the odd one out.
    s->config.single.iterations = 2;
    train::run_single_stage(context(), s->specs.front(), s->shared, s->checkpoint("warmup"), false);
  }
  return *s;
}

// Wall-clock stamps (seconds since shared.start) of one series' first and last logged iteration.
struct Span {
  double first = 0, last = 0;
  int first_it = 0, last_it = 0;
  int intervals() const { return last_it - first_it; }
};
Span span_of(const std::vector<train::CurveRow>& rows, const std::string& series) {
  Span s;
  bool any = false;
  for (const auto& r : rows) {
    if (r.series != series) continue;
    if (!any || r.iteration < s.first_it) s.first = r.seconds, s.first_it = r.iteration;
    if (!any || r.iteration > s.last_it) s.last = r.seconds, s.last_it = r.iteration;
    any = true;
  }
  if (!any || s.intervals() < 1) throw std::runtime_error("no two logged iterations of " + series);
  return s;
}

// Seconds per iteration from iteration 1's stamp to the last one's: leaves out the first iteration
// (buffers allocated, first launches) and the checkpoint at the end; the job's construction (agent, kernels
// from the program cache, optimisers) happens before either stamp.
double steady_seconds(const train::CurveLog& curves, const std::string& series) {
  const Span s = span_of(curves.rows(), series);
  return (s.last - s.first) / s.intervals();
}

void common_counters(benchmark::State& state, const TrainSetup& s, double seconds_per_it, int gaussians) {
  state.counters["s_per_it"] = seconds_per_it;
  state.counters["gaussians"] = gaussians;
  state.counters["pixels"] = s.pixels();
  state.counters["peak_rss_MiB"] = peak_rss_mib();
  state.SetItemsProcessed(static_cast<int64_t>(state.iterations() * s.pixels()));  // pixels trained per second
  // The rasterizer's compositing shape as the stages resolve it (device rule or HANDSPLAT_RASTER_SHAPE).
  const auto shape = ops::resolve_shape(ops::RasterShape::kAuto, context().info());
  state.SetLabel(context().info().name + ", " + ops::shape_name(shape) + " shape" +
                 (s.shared.lpips ? "" : ", vgg off (no LPIPS weights)"));
}

// Stage 1 of one agent alone: run_single_stage from the initialisation, resume = false.
void BM_SingleStage(benchmark::State& state, int size, io::Agent which) {
  TrainSetup& s = setup(size);
  const AgentSpec& spec = s.spec(which);
  s.config.single.iterations = single_iterations();
  double per_it = 0, setup_s = 0, stage_s = 0;
  for (auto _ : state) {
    s.curves.clear();
    const auto t0 = std::chrono::steady_clock::now();
    const auto r = train::run_single_stage(context(), spec, s.shared, s.checkpoint("single_" + spec.name()), false);
    const double call = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    per_it = steady_seconds(s.curves, r.series);
    state.SetIterationTime(per_it);
    setup_s = call - r.seconds;
    stage_s = r.seconds;
  }
  common_counters(state, s, per_it, spec.init.count);
  state.counters["stage_s_per_it"] = stage_s / s.config.single.iterations;  // first iteration and checkpoint included
  state.counters["setup_s"] = setup_s;                                      // the job's constructor
  state.counters["train_iterations"] = s.config.single.iterations;
}

// The three stage-1 jobs through the scheduler, one after another and then on three threads, the same
// iterations each. A round is one iteration of every job. Steady state: sequential, the sum over jobs of
// each one's span; parallel, from the earliest job's first-iteration stamp to the latest job's last, which
// still holds the tails of the later jobs' first iterations, so the speed-up is if anything understated.
void BM_SingleJobs(benchmark::State& state, int size) {
  TrainSetup& s = setup(size);
  s.config.single.iterations = single_iterations();
  std::vector<fs::path> ckpts;
  for (const auto& spec : s.specs) ckpts.push_back(s.checkpoint("jobs_" + spec.name()));
  double seq_round = 0, par_round = 0, seq_wall = 0, par_wall = 0;
  for (auto _ : state) {
    for (bool parallel : {false, true}) {
      s.config.parallel = parallel;
      s.curves.clear();
      const auto report = train::run_single_jobs(context(), s.specs, s.shared, ckpts, false);
      const auto rows = s.curves.rows();
      double sum = 0, lo = 1e300, hi = -1e300;
      int intervals = 0;
      for (const auto& job : report.jobs) {
        const Span sp = span_of(rows, job.series);
        sum += sp.last - sp.first;
        lo = std::min(lo, sp.first);
        hi = std::max(hi, sp.last);
        intervals = sp.intervals();
      }
      const double wall = report.seconds / s.config.single.iterations;
      if (parallel) {
        par_round = (hi - lo) / intervals;
        par_wall = wall;
      } else {
        seq_round = sum / intervals;
        seq_wall = wall;
      }
    }
    state.SetIterationTime(par_round);
  }
  s.config.parallel = true;
  common_counters(state, s, par_round, s.gaussians());
  state.counters["s_per_round_parallel"] = par_round;
  state.counters["s_per_round_sequential"] = seq_round;
  state.counters["speedup"] = par_round > 0 ? seq_round / par_round : 0;
  // Whole run_single_jobs call per round: job construction, first iterations and checkpoints included.
  state.counters["wall_s_per_round_parallel"] = par_wall;
  state.counters["wall_s_per_round_sequential"] = seq_wall;
  state.counters["wall_speedup"] = par_wall > 0 ? seq_wall / par_wall : 0;
  state.counters["train_iterations"] = s.config.single.iterations;
}

// Stage 2 on untrained agents built in one context (the timing does not depend on what stage 1 learnt):
// the fast profile's frames per iteration (batch_frames; -1 = every frame), hands' Γ only, fresh checkpoint each time.
void BM_JointStage(benchmark::State& state, int size) {
  TrainSetup& s = setup(size);
  s.config.joint.iterations = joint_iterations();
  ocl::Queue q = context().make_queue();
  std::vector<std::unique_ptr<train::AgentModel>> agents;
  std::vector<train::AgentModel*> ptrs;
  for (const auto& spec : s.specs) {
    agents.push_back(std::make_unique<train::AgentModel>(context(), q, spec));
    ptrs.push_back(agents.back().get());
  }
  double per_it = 0, setup_s = 0, stage_s = 0;
  int run = 0;
  for (auto _ : state) {
    s.curves.clear();
    const auto t0 = std::chrono::steady_clock::now();
    const auto r =
        train::run_joint_stage(context(), q, ptrs, s.shared, s.checkpoint("joint_" + std::to_string(run++)), false);
    const double call = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    per_it = steady_seconds(s.curves, "joint");
    state.SetIterationTime(per_it);
    setup_s = call - r.seconds;
    stage_s = r.seconds;
  }
  const int frames = s.config.joint.batch_frames < 0 ? s.sequence.num_frames() : s.config.joint.batch_frames;
  common_counters(state, s, per_it, s.gaussians());
  state.SetItemsProcessed(static_cast<int64_t>(state.iterations() * s.pixels() * frames));
  state.counters["frames_per_it"] = frames;
  state.counters["s_per_frame"] = per_it / frames;
  state.counters["stage_s_per_it"] = stage_s / s.config.joint.iterations;
  state.counters["setup_s"] = setup_s;  // the job's constructor, with the pose cache of every frame
  state.counters["train_iterations"] = s.config.joint.iterations;
}

}  // namespace
// The README's main job as a user runs it: `fast` profile on the bundled sample, every output, evaluation
// included. Smoke mode cuts it to 4 frames and a few iterations so the wiring is still exercised.
void BM_FastProfile(benchmark::State& state) {
  train::ReconstructOptions o;
  o.sequence_dir = source_dir() / "data" / "sample";
  o.models_dir = source_dir() / "data" / "models";
  o.out_dir = temp_root() / "fast_profile";
  o.config = train::profile_config("fast");
  o.quiet = true;
  if (smoke()) {
    o.config.frame_count = 4;
    o.config.single.iterations = 2;
    o.config.joint.iterations = 2;
  }
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    const nlohmann::json s = train::reconstruct(o);
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    state.SetIterationTime(wall);
    state.counters["wall_s"] = wall;
    state.counters["single_s"] = s["timings"]["single_seconds"].get<double>();
    state.counters["joint_s"] = s["timings"]["joint_seconds"].get<double>();
    state.counters["cd_h_initial"] = s["metrics"]["initial"]["cd_h"].get<double>();
    state.counters["cd_h_joint"] = s["metrics"]["joint"]["cd_h"].get<double>();
    state.counters["psnr_joint_db"] = s["psnr_masked_db"]["joint"].get<double>();
  }
  state.counters["peak_rss_MiB"] = peak_rss_mib();
}

}  // namespace handsplat::bench

// Registered size by size, so every 256² case runs (and reads the peak RSS) before the first 512² one.
// Each call trains several iterations itself, hence one benchmark iteration; the reported time is the
// steady-state wall time of one training iteration (or round), set by hand.
int main(int argc, char** argv) {
  namespace b = handsplat::bench;
  using handsplat::io::Agent;
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  std::vector<int> sizes = {256};
  if (!b::smoke()) sizes.push_back(512);
  // A trainer error (missing data, a non-finite gradient) fails that case with its message and makes the
  // exit status non-zero (so bench.smoke.train fails), without stopping the other cases.
  static bool failed = false;
  auto add = [](const std::string& name, auto fn) {
    benchmark::RegisterBenchmark(name.c_str(),
                                 [fn](benchmark::State& st) {
                                   try {
                                     fn(st);
                                   } catch (const std::exception& e) {
                                     failed = true;
                                     st.SkipWithError(e.what());
                                   }
                                 })
        ->Iterations(1)
        ->UseManualTime()
        ->Unit(benchmark::kMillisecond);
  };
  for (int size : sizes) {
    const std::string tail = fmt::format("/{}", size);
    for (Agent a : {Agent::kRight, Agent::kLeft, Agent::kObject})
      add(std::string("BM_SingleStage/") + handsplat::io::agent_name(a) + tail,
          [size, a](benchmark::State& st) { b::BM_SingleStage(st, size, a); });
    add("BM_SingleJobs" + tail, [size](benchmark::State& st) { b::BM_SingleJobs(st, size); });
    add("BM_JointStage" + tail, [size](benchmark::State& st) { b::BM_JointStage(st, size); });
  }
  add("BM_FastProfile/sample", [](benchmark::State& st) { b::BM_FastProfile(st); });
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return failed ? 1 : 0;
}
