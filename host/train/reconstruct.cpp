// The whole run: input checks, agents, stage 1 through the scheduler, stage 2 on the merged queue,
// outputs, evaluation and summary.json. Partners: include/handsplat/train/reconstruct.hpp.
#include "handsplat/train/reconstruct.hpp"

#include <fmt/format.h>

#include <fstream>
#include <memory>

#include "handsplat/cl/context.hpp"
#include "handsplat/cl/profiler.hpp"
#include "handsplat/eval/prediction.hpp"
#include "handsplat/io/atomic_file.hpp"
#include "handsplat/io/lpips_weights.hpp"
#include "handsplat/io/tensor_archive.hpp"
#include "handsplat/models/agent_init.hpp"
#include "handsplat/ops/loss/lbs_loss.hpp"
#include "handsplat/train/checkpoint_key.hpp"
#include "handsplat/train/joint_stage.hpp"
#include "handsplat/train/occlusion_band.hpp"
#include "handsplat/train/op_options.hpp"
#include "handsplat/train/outputs.hpp"
#include "handsplat/train/scheduler.hpp"

namespace handsplat::train {

namespace fs = std::filesystem;

namespace {

nlohmann::json metrics_json(const eval::Evaluation& e) {
  nlohmann::json j = eval::to_json(e);
  j.erase("frames");  // per-frame scores live in the evaluation files under stages/
  return j;
}

nlohmann::json stage_json(const StageResult& r) {
  return {{"iterations", r.iterations},
          {"iterations_run", r.iterations_run},
          {"seconds", r.seconds},
          {"seconds_per_iteration", r.iterations_run ? r.seconds / r.iterations_run : 0.0},
          {"first_total_loss", r.first_total},
          {"last_total_loss", r.last_total}};
}

}  // namespace

nlohmann::json reconstruct(const ReconstructOptions& o) {
  const auto start = std::chrono::steady_clock::now();
  auto since = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(); };
  const TrainConfig& cfg = o.config;
  validate(cfg, "configuration");
  // Input first: every problem is reported before anything is trained or written.
  io::SequenceLoadOptions lo;
  lo.first = cfg.first_frame;
  lo.count = cfg.frame_count;
  lo.stride = cfg.frame_stride;
  lo.downscale = cfg.downscale;
  lo.load_ground_truth = o.evaluate;
  const io::Sequence seq = io::load_sequence(o.sequence_dir, lo);
  const bool has_gt = o.evaluate && seq.ground_truth.has_value();
  const eval::HandModels hand_models = hand_models_for(seq, o.models_dir);
  const std::vector<AgentSpec> specs = build_specs(seq, hand_models, cfg);
  auto lpips = io::find_lpips_weights(o.lpips_dir);

  // What the run trains on besides its configuration: a resume must see the same inputs.
  const nlohmann::json run = {{"sequence", fs::absolute(o.sequence_dir).lexically_normal().string()},
                              {"frames",
                               [&] {
                                 std::vector<int> f;
                                 for (const auto& fr : seq.frames) f.push_back(fr.source_index);
                                 return f;
                               }()},
                              {"hand_model", seq.hand_model},
                              {"models", fs::absolute(o.models_dir).lexically_normal().string()},
                              {"lpips", lpips.weights ? nlohmann::json(lpips.source.string()) : nlohmann::json()}};
  const fs::path out = o.out_dir;
  const fs::path config_file = out / "config.json", run_file = out / "run.json";
  bool restart_joint = false;
  if (o.resume) {
    if (!fs::exists(config_file) || !fs::exists(run_file))
      throw std::runtime_error(
          fmt::format("{}: nothing to resume (no config.json and run.json of an earlier run)", out.string()));
    const TrainConfig stored = load_config(config_file);
    auto first_difference = [](const nlohmann::json& a, const nlohmann::json& b) {
      const auto diff = nlohmann::json::diff(a, b);
      return diff.empty() ? std::string("?") : diff[0].value("path", std::string("?"));
    };
    if (single_stage_key(stored) != single_stage_key(cfg))
      throw std::runtime_error(
          fmt::format("{}: the earlier run used another configuration (first difference at '{}'); "
                      "resume without --config/--profile to use the stored one",
                      config_file.string(), first_difference(single_stage_key(stored), single_stage_key(cfg))));
    // Only joint.* changed: stage 1 is reused, stage 2 starts again.
    restart_joint = resume_key(stored) != resume_key(cfg);
    nlohmann::json stored_run;
    try {
      std::ifstream in(run_file);
      stored_run = nlohmann::json::parse(in);
    } catch (const nlohmann::json::exception& e) {
      throw std::runtime_error(fmt::format("{}: not valid JSON: {}", run_file.string(), e.what()));
    }
    if (stored_run != run)
      throw std::runtime_error(
          fmt::format("{}: the earlier run had other inputs (first difference at '{}'); resume with "
                      "the same sequence, frames, hand models and LPIPS weights",
                      run_file.string(), first_difference(stored_run, run)));
  } else {
    // A fresh run never picks up another run's state.
    std::error_code ec;
    fs::remove_all(out / "checkpoints", ec);
    fs::remove(out / "curves.csv", ec);
    fs::remove(out / "train.log", ec);
  }
  fs::create_directories(out / "checkpoints");
  if (restart_joint) fs::remove(out / "checkpoints" / "joint.bin");
  io::write_file_atomically(config_file, to_json(cfg).dump(2) + "\n");
  io::write_file_atomically(run_file, run.dump(2) + "\n");
  Progress progress(out / "train.log", o.quiet);
  std::vector<std::string> warnings;
  progress.message(fmt::format(
      "handsplat reconstruct: {} ({} frames, {}x{}, agents {}) -> {} [profile {}]", o.sequence_dir.string(),
      seq.num_frames(), seq.intrinsics.width, seq.intrinsics.height,
      [&] {
        std::string s;
        for (const auto& sp : specs) s += (s.empty() ? "" : ", ") + fmt::format("{} {}", sp.name(), sp.init.count);
        return s;
      }(),
      out.string(), cfg.profile));
  if (!lpips.weights) {
    warnings.push_back(lpips.warning);
    progress.message("warning: " + lpips.warning);
  }
  if (restart_joint) progress.message("joint.* differs from the earlier run: stage 1 is reused, stage 2 starts again");

  ocl::ContextOptions copts;
  copts.device = o.device;
  ocl::Context ctx(copts);
  progress.message(fmt::format("device: {} {} ({})", ctx.info().id(), ctx.info().name, ctx.info().platform_name));
  const TargetImages targets(seq);
  CurveLog curves;
  if (o.resume && fs::exists(out / "curves.csv")) curves = CurveLog::read_csv(out / "curves.csv");
  RunShared shared;
  shared.sequence = &seq;
  shared.targets = &targets;
  shared.config = &cfg;
  shared.lpips = lpips.weights ? &*lpips.weights : nullptr;
  std::optional<OcclusionBands> occlusion;
  int object_band = cfg.single.occlusion_band_object;
  if (object_band > 0 && seq.has(io::Agent::kObject) &&
      !(seq.initial.object && seq.initial.object->mesh.num_faces() > 0)) {
    object_band = 0;
    warnings.push_back("single.occlusion_band_object is off: the initial estimate's object has no mesh faces");
    progress.message("warning: " + warnings.back());
  }
  if ((cfg.single.occlusion_band > 0 || object_band > 0) && specs.size() > 1) {
    occlusion.emplace(seq, specs, OcclusionBandOptions{cfg.single.occlusion_band, cfg.single.occlusion_tolerance},
                      OcclusionBandOptions{object_band, cfg.single.occlusion_tolerance});
    shared.occlusion = &*occlusion;
  }
  shared.curves = &curves;
  shared.progress = &progress;
  shared.stop = o.stop;
  shared.stop_after = o.stop_after;
  shared.start = start;

  nlohmann::json summary = {{"format", "handsplat-run-summary"},
                            {"version", 1},
                            {"sequence", fs::absolute(o.sequence_dir).string()},
                            {"profile", cfg.profile},
                            {"frames", seq.num_frames()},
                            {"image_size", {seq.intrinsics.width, seq.intrinsics.height}},
                            {"device", fmt::format("{} {}", ctx.info().id(), ctx.info().name)}};
  nlohmann::json metrics = nlohmann::json::object(), psnr = nlohmann::json::object(),
                 timings = nlohmann::json::object();
  nlohmann::json psnr_agent = nlohmann::json::object();
  auto record_psnr = [&](const std::string& stage, const SequencePsnr& p) {
    psnr[stage] = p.masked;
    psnr_agent[stage] = agent_psnr_json(seq, p);
    progress.message(fmt::format("{}: PSNR {}", stage, format_psnr(seq, p)));
  };
  auto evaluate_stage = [&](const std::string& name, const fs::path& dir) {
    if (!has_gt) return;
    const auto ev = eval::evaluate_prediction_folder(dir, o.sequence_dir, o.models_dir);
    eval::write_evaluation_json(dir / "evaluation.json", ev);
    metrics[name] = metrics_json(ev);
    progress.message(
        fmt::format("{}: CD_h {} cm², CD {} cm², F10 {} %", name, ev.cd_h ? fmt::format("{:.2f}", *ev.cd_h) : "n/a",
                    ev.cd ? fmt::format("{:.2f}", *ev.cd) : "n/a", ev.f10 ? fmt::format("{:.1f}", *ev.f10) : "n/a"));
  };
  const bool has_object = seq.has(io::Agent::kObject);
  ocl::Profiler profiler;
  ocl::Queue q = ctx.make_queue(&profiler);
  auto flush_curves = [&] { curves.write_csv(out / "curves.csv"); };

  // The initial estimate, scored the same way as the stages (a prediction folder of its own).
  if (has_object) {
    std::vector<float> pts;
    for (int v = 0; v < seq.initial.object->mesh.num_vertices(); ++v)
      for (int c = 0; c < 3; ++c) pts.push_back(static_cast<float>(seq.initial.object->mesh.vertices(v, c)));
    PredictionTracks init{seq.initial.right, seq.initial.left, seq.initial.object, pts};
    write_prediction_folder(out / "stages" / "initial", seq, init);
    evaluate_stage("initial", out / "stages" / "initial");
  }
  std::vector<std::unique_ptr<AgentModel>> agents;
  std::vector<AgentModel*> ptrs;
  for (const auto& s : specs) {
    agents.push_back(std::make_unique<AgentModel>(ctx, q, s));
    ptrs.push_back(agents.back().get());
  }
  record_psnr("initial", masked_psnr_of_sequence(ctx, q, seq, ptrs, cfg, out, "initial"));
  timings["setup_seconds"] = since();

  // Stage 1: one job per agent, in parallel queues.
  std::vector<fs::path> ckpts;
  for (const auto& s : specs) ckpts.push_back(out / "checkpoints" / fmt::format("single_{}.bin", s.name()));
  SchedulerReport single;
  try {
    single = run_single_jobs(ctx, specs, shared, ckpts, o.resume);
  } catch (...) {
    flush_curves();  // interrupted or failed: the rows logged so far are kept
    throw;
  }
  for (size_t i = 0; i < specs.size(); ++i) agents[i]->load(q, io::read_tensor_archive(ckpts[i]));
  // Each agent's Gaussians after stage 1 (the object's change under single.densify).
  for (size_t i = 0; i < specs.size(); ++i) summary["gaussians"][specs[i].name()] = agents[i]->size();
  timings["single_seconds"] = single.seconds;
  record_psnr("single", masked_psnr_of_sequence(ctx, q, seq, ptrs, cfg, out, "single"));
  auto object_points = [&] {
    for (auto* a : ptrs)
      if (!a->is_hand()) return a->canonical_gaussians(q).means;
    return std::vector<float>();
  };
  if (has_object) {
    write_prediction_folder(out / "stages" / "single", seq, tracks_of(seq, ptrs, object_points()));
    evaluate_stage("single", out / "stages" / "single");
  }

  // Stage 2: every agent on the merged queue, hands' translations only.
  StageResult joint;
  const double joint_start = since();
  try {
    joint = run_joint_stage(ctx, q, ptrs, shared, out / "checkpoints" / "joint.bin", o.resume);
  } catch (...) {
    flush_curves();  // interrupted or failed: the rows logged so far are kept
    throw;
  }
  timings["joint_seconds"] = since() - joint_start;

  // Outputs.
  const double out_start = since();
  fs::create_directories(out / "gaussians");
  for (auto* a : ptrs) write_canonical_ply(out / "gaussians" / (a->name() + ".ply"), a->canonical_gaussians(q));
  if (has_object) {
    write_prediction_folder(out, seq, tracks_of(seq, ptrs, object_points()));
    evaluate_stage("joint", out);
  }
  if (o.write_outputs)
    record_psnr("joint", write_frame_outputs(ctx, q, out, seq, ptrs, cfg, warnings, "joint"));
  else
    record_psnr("joint", masked_psnr_of_sequence(ctx, q, seq, ptrs, cfg, out, "joint"));
  flush_curves();
  curves.write_plot_png(out / "curves.png");
  timings["outputs_seconds"] = since() - out_start;
  timings["total_seconds"] = since();

  // Device time per kernel: the stage-1 jobs' queues folded, and the main queue (evaluation renders,
  // the joint stage, outputs).
  auto kernel_table = [](const std::vector<std::vector<ocl::KernelTiming>>& lists) {
    std::map<std::string, ocl::KernelTiming> kernels;
    for (const auto& ks : lists)
      for (const auto& k : ks) {
        auto& e = kernels[k.name];
        e.name = k.name;
        e.count += k.count;
        e.total_ms += k.total_ms;
      }
    std::vector<ocl::KernelTiming> sorted;
    for (auto& [n, k] : kernels) sorted.push_back(k);
    std::sort(sorted.begin(), sorted.end(), [](auto& a, auto& b) { return a.total_ms > b.total_ms; });
    nlohmann::json j = nlohmann::json::array();
    for (const auto& k : sorted) j.push_back({{"name", k.name}, {"count", k.count}, {"total_ms", k.total_ms}});
    return j;
  };
  std::vector<std::vector<ocl::KernelTiming>> single_kernels;
  for (const auto& j : single.jobs) single_kernels.push_back(j.kernels);
  const nlohmann::json kj = {{"single", kernel_table(single_kernels)},
                             {"main_queue", kernel_table({profiler.collect()})}};

  nlohmann::json stages = {{"single", nlohmann::json::object()}, {"joint", stage_json(joint)}};
  for (size_t i = 0; i < specs.size(); ++i) {
    stages["single"][specs[i].name()] = stage_json(single.jobs[i]);
    stages["single"][specs[i].name()]["device"] = single.devices[i];
  }
  summary["stages"] = stages;
  summary["timings"] = timings;
  summary["kernels"] = kj;
  summary["psnr_masked_db"] = psnr;
  summary["psnr_agent_db"] = psnr_agent;
  summary["metrics"] = has_gt ? metrics : nlohmann::json();
  summary["warnings"] = warnings;
  summary["config"] = to_json(cfg);
  io::write_file_atomically(out / "summary.json", summary.dump(2) + "\n");
  progress.message(fmt::format("PSNR in the masks: initial {:.2f} dB, single {:.2f} dB, joint {:.2f} dB",
                               psnr["initial"].get<double>(), psnr["single"].get<double>(),
                               psnr["joint"].get<double>()));
  progress.message(fmt::format("done in {:.1f} s; wrote {}", since(), (out / "summary.json").string()));
  return summary;
}

}  // namespace handsplat::train
