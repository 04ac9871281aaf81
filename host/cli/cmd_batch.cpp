// `handsplat batch MANIFEST --out ROOT [--index I]`: the sequences of a manifest, each into ROOT/<name>/
// with --resume semantics (batch/runner.hpp); --index (default $SLURM_ARRAY_TASK_ID) runs one entry, as a
// job array's task does. SIGINT or SIGTERM checkpoints the running sequence and ends with 130.
// Partners: include/handsplat/batch/runner.hpp, tools/slurm/, docs/batch.md.
#include <fmt/format.h>

#include <atomic>
#include <csignal>
#include <memory>
#include <optional>

#include "commands.hpp"
#include "handsplat/batch/manifest.hpp"
#include "handsplat/batch/runner.hpp"

namespace handsplat::cli {

namespace {

struct BatchCliOptions {
  std::string manifest;
  std::string out;
  int index = -1;
  std::string models = "data/models";
  std::string lpips;
  bool quiet = false;
  bool list = false;
  int stop_after = -1;
};

std::atomic<bool> g_batch_stop{false};

// SIGTERM too: SLURM sends it before a job's time limit (and on scancel), so the running sequence
// saves its checkpoints and a resubmitted array continues from them.
extern "C" void on_batch_signal(int sig) {
  g_batch_stop.store(true);
  std::signal(sig, SIG_DFL);  // a second signal ends the process at once
}

}  // namespace

void register_batch(CLI::App& app, GlobalOptions& global, Action& action) {
  auto o = std::make_shared<BatchCliOptions>();
  auto* cmd = app.add_subcommand("batch", "Reconstruct every sequence of a manifest (or one entry of it), resumable");
  cmd->add_option("MANIFEST", o->manifest, "Manifest JSON: sequences, base configuration, output root (docs/batch.md)")
      ->required()
      ->check(CLI::ExistingFile);
  cmd->add_option("--out", o->out, "Output root, one folder per sequence (default: the manifest's \"output\")");
  cmd->add_option("--index", o->index, "Run only this entry of the manifest (0-based; a job array's task id)")
      ->envname("SLURM_ARRAY_TASK_ID")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--models", o->models, "Hand models folder when the manifest names none")
      ->envname("HANDSPLAT_MODELS")
      ->capture_default_str();
  cmd->add_option("--lpips", o->lpips, "LPIPS-VGG weights folder (docs/lpips.md); default $HANDSPLAT_LPIPS_WEIGHTS");
  cmd->add_option("--device", global.device, "OpenCL device: P:D or part of its name")->envname("HANDSPLAT_DEVICE");
  cmd->add_flag("--quiet", o->quiet, "No per-iteration progress (each sequence's train.log still has it)");
  cmd->add_flag("--list", o->list, "Print index, name and state of every entry and exit");
  // Tests only (hidden): interrupt each training job after this many iterations, as SIGINT would.
  cmd->add_option("--stop-after", o->stop_after)->group("");
  cmd->callback([o, &global, &action] {
    action = [o, &global] {
      const batch::Manifest m = batch::load_manifest(o->manifest);
      batch::BatchOptions bo;
      bo.root = !o->out.empty() ? std::filesystem::path(o->out) : m.output;
      if (bo.root.empty())
        throw std::runtime_error(
            fmt::format("{}: no output root: give --out ROOT or \"output\" in the manifest", o->manifest));
      if (o->list) {
        fmt::print("{}", batch::list_entries(m, bo.root));
        return 0;
      }
      if (o->index >= 0) bo.index = o->index;
      bo.models_dir = o->models;
      bo.lpips_dir = o->lpips;
      bo.device = global.device;
      bo.quiet = o->quiet;
      bo.stop = &g_batch_stop;
      bo.stop_after = o->stop_after;
      std::signal(SIGINT, on_batch_signal);
      std::signal(SIGTERM, on_batch_signal);
      const batch::BatchResult r = batch::run_batch(m, bo);
      std::string counts;
      for (const char* what : {"done", "skipped", "failed", "interrupted", "not run"})
        if (const int n = r.count(what)) counts += fmt::format("{}{} {}", counts.empty() ? "" : ", ", n, what);
      fmt::print("batch: {} of {} sequences: {}; report: handsplat report {}\n", r.outcomes.size(), m.sequences.size(),
                 counts, bo.root.string());
      if (r.interrupted) fmt::print(stderr, "handsplat: batch interrupted; run the same command again to continue\n");
      return r.exit_code();
    };
  });
}

}  // namespace handsplat::cli
