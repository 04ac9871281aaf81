// The batch loop: per sequence, decide skip / resume / fresh from its folder, run reconstruct, score
// the stages against a separate ground truth where the manifest gives one, and record the outcome in
// status.json (atomically, before and after, so a killed task leaves "running"). Partners:
// include/handsplat/batch/runner.hpp, train/reconstruct.hpp, eval/prediction.hpp.
#include "handsplat/batch/runner.hpp"

#include <fmt/format.h>

#include <chrono>
#include <fstream>
#include <stdexcept>

#include "handsplat/eval/prediction.hpp"
#include "handsplat/train/reconstruct.hpp"
#include "handsplat/train/run_state.hpp"

namespace handsplat::batch {

namespace fs = std::filesystem;

namespace {

// Where each stage's prediction folder lies in a reconstruct output folder (train/reconstruct.cpp).
const std::vector<std::pair<std::string, fs::path>> kStageFolders = {
    {"initial", fs::path("stages") / "initial"}, {"single", fs::path("stages") / "single"}, {"joint", fs::path()}};

nlohmann::json read_json_file(const fs::path& file) {
  std::ifstream in(file);
  try {
    return nlohmann::json::parse(in);
  } catch (const nlohmann::json::exception& e) {
    throw std::runtime_error(fmt::format("{}: not valid JSON: {}", file.string(), e.what()));
  }
}

// Every stage's prediction against the truth in `gt` (a sequence folder with gt.json); evaluation.json
// beside each prediction, as reconstruct writes it for a sequence with its own truth.
nlohmann::json evaluate_stages(const fs::path& out, const fs::path& gt, const fs::path& models) {
  nlohmann::json metrics = nlohmann::json::object();
  for (const auto& [stage, sub] : kStageFolders) {
    const fs::path dir = sub.empty() ? out : out / sub;
    if (!fs::exists(dir / eval::kPredictionFile)) continue;
    const eval::Evaluation ev = eval::evaluate_prediction_folder(dir, gt, models);
    eval::write_evaluation_json(dir / "evaluation.json", ev);
    nlohmann::json j = eval::to_json(ev);
    j.erase("frames");
    metrics[stage] = j;
  }
  return metrics.empty() ? nlohmann::json() : metrics;
}

// The first path where a finished run's configuration differs from the one the manifest now gives.
std::string config_difference(const fs::path& out, const train::TrainConfig& config) {
  const fs::path file = out / "summary.json";
  if (!fs::exists(file)) return {};
  const nlohmann::json summary = read_json_file(file);
  if (!summary.contains("config")) return {};
  const auto diff = nlohmann::json::diff(summary["config"], train::to_json(config));
  return diff.empty() ? std::string() : diff[0].value("path", std::string("?"));
}

}  // namespace

int BatchResult::count(const std::string& result) const {
  int n = 0;
  for (const auto& o : outcomes) n += o.result == result;
  return n;
}

int BatchResult::exit_code() const {
  if (interrupted) return 130;
  return count("failed") > 0 ? 1 : 0;
}

BatchResult run_batch(const Manifest& m, const BatchOptions& o) {
  if (o.root.empty()) throw std::runtime_error("batch: no output root (give --out, or \"output\" in the manifest)");
  const int n = static_cast<int>(m.sequences.size());
  if (o.index && (*o.index < 0 || *o.index >= n))
    throw std::runtime_error(fmt::format("{}: index {} is out of range, the manifest has {} sequences (0..{})",
                                         m.file.string(), *o.index, n, n - 1));
  write_batch_index(o.root, m);
  const fs::path models = m.models.empty() ? o.models_dir : m.models;

  BatchResult result;
  for (int i = 0; i < n; ++i) {
    if (o.index && i != *o.index) continue;
    const ManifestSequence& s = m.sequences[i];
    const fs::path out = o.root / s.name;
    SequenceOutcome outcome{s.name, "", "", 0.0};
    const std::string tag = fmt::format("batch [{}/{}] {}", i + 1, n, s.name);
    if (result.interrupted || (o.stop && o.stop->load())) {
      result.interrupted = true;
      outcome.result = "not run";
      result.outcomes.push_back(outcome);
      continue;
    }
    std::optional<SequenceStatus> previous;
    try {
      previous = read_status(out);
    } catch (const std::exception& e) {
      fmt::print("{}: {}; starting it again\n", tag, e.what());  // a damaged status is no reason to stop
    }
    if (previous && previous->state == State::kDone) {
      outcome.result = "skipped";
      try {
        const std::string diff = config_difference(out, s.config);
        if (!diff.empty())
          outcome.message =
              fmt::format("finished with another configuration (first difference at '{}'); remove {} to run it again",
                          diff, out.string());
      } catch (const std::exception& e) {
        outcome.message = e.what();  // an unreadable summary.json is said, but the done status is what counts
      }
      fmt::print("{}: finished earlier, skipped{}\n", tag, outcome.message.empty() ? "" : " (" + outcome.message + ")");
      std::fflush(stdout);
      result.outcomes.push_back(outcome);
      continue;
    }

    SequenceStatus st;
    st.name = s.name;
    st.sequence = s.path;
    st.ground_truth = s.ground_truth;
    st.attempts = (previous ? previous->attempts : 0) + 1;
    st.wall_seconds = previous ? previous->wall_seconds : 0.0;
    st.started = utc_now();
    st.state = State::kRunning;
    write_status(out, st);
    const auto t0 = std::chrono::steady_clock::now();
    const bool finished_run = fs::exists(out / "summary.json");
    const bool resume = !finished_run && fs::exists(out / "config.json") && fs::exists(out / "run.json");
    fmt::print("{}: {}\n", tag,
               finished_run ? "training finished earlier; scoring it"
               : resume     ? "resuming from its checkpoints"
                            : "starting");
    std::fflush(stdout);
    if (resume) outcome.message = "resumed";
    try {
      if (!fs::is_directory(s.path))
        throw std::runtime_error(fmt::format("{}: the sequence folder does not exist", s.path.string()));
      if (!s.ground_truth.empty() && !fs::is_directory(s.ground_truth))
        throw std::runtime_error(fmt::format("{}: the ground-truth folder does not exist", s.ground_truth.string()));
      if (!finished_run) {
        train::ReconstructOptions ro;
        ro.sequence_dir = s.path;
        ro.out_dir = out;
        ro.models_dir = models;
        ro.lpips_dir = o.lpips_dir;
        ro.config = s.config;
        ro.resume = resume;
        ro.device = o.device;
        ro.quiet = o.quiet;
        ro.write_outputs = o.write_outputs;
        ro.evaluate = s.ground_truth.empty();  // else scored below against the manifest's truth
        ro.stop = o.stop;
        ro.stop_after = o.stop_after;
        train::reconstruct(ro);
      }
      if (!s.ground_truth.empty()) {
        st.metrics = evaluate_stages(out, s.ground_truth, models);
      } else {
        const nlohmann::json summary = read_json_file(out / "summary.json");
        st.metrics = summary.contains("metrics") ? summary["metrics"] : nlohmann::json();
      }
      st.state = State::kDone;
      outcome.result = "done";
    } catch (const train::Interrupted& e) {
      st.state = State::kInterrupted;
      st.error = e.what();
      outcome.result = "interrupted";
      outcome.message = e.what();
      result.interrupted = true;
    } catch (const std::exception& e) {
      st.state = State::kFailed;
      st.error = e.what();
      // reconstruct's resume errors speak of its own options; here the remedy is the folder.
      if (resume)
        st.error += fmt::format(" [while resuming {}: remove that folder to start the sequence afresh]", out.string());
      outcome.result = "failed";
      outcome.message = st.error;
    }
    outcome.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    st.wall_seconds += outcome.seconds;
    st.finished = utc_now();
    write_status(out, st);
    fmt::print("{}: {} in {:.1f} s{}\n", tag, outcome.result, outcome.seconds, st.error.empty() ? "" : ": " + st.error);
    std::fflush(stdout);
    result.outcomes.push_back(outcome);
  }
  return result;
}

std::string list_entries(const Manifest& m, const fs::path& root) {
  std::string s;
  for (size_t i = 0; i < m.sequences.size(); ++i) {
    std::string state = "new";
    try {
      if (const auto st = read_status(root / m.sequences[i].name)) state = state_name(st->state);
    } catch (const std::exception&) {
      state = "unreadable";
    }
    s += fmt::format("{}\t{}\t{}\n", i, m.sequences[i].name, state);
  }
  return s;
}

}  // namespace handsplat::batch
