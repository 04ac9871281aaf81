// `handsplat reconstruct [SEQ_DIR] --out OUT_DIR [--config FILE | --profile NAME]`: both hands and the
// object of a sequence as Gaussian splats, in two stages (train/reconstruct.hpp). Ctrl-C saves a
// checkpoint that --resume continues from. Partners: include/handsplat/train/reconstruct.hpp, docs/training.md.
#include <fmt/format.h>

#include <atomic>
#include <csignal>
#include <filesystem>
#include <iostream>
#include <memory>

#include "commands.hpp"
#include "handsplat/train/reconstruct.hpp"
#include "handsplat/train/run_state.hpp"

namespace handsplat::cli {

namespace {

constexpr const char* kSampleSequence = "data/sample";

struct ReconstructCliOptions {
  std::string sequence;
  std::string out;
  std::string config;
  std::string profile;
  std::string models = "data/models";
  std::string lpips;
  bool resume = false;
  bool print_config = false;
  bool quiet = false;
};

std::atomic<bool> g_stop{false};

extern "C" void on_interrupt(int) {
  g_stop.store(true);
  std::signal(SIGINT, SIG_DFL);  // a second Ctrl-C ends the process at once
}

}  // namespace

void register_reconstruct(CLI::App& app, GlobalOptions& global, Action& action) {
  auto o = std::make_shared<ReconstructCliOptions>();
  auto* cmd = app.add_subcommand(
      "reconstruct", "Reconstruct both hands and the object of a sequence as 3D Gaussian splats (two stages)");
  cmd->add_option("SEQ_DIR", o->sequence, "Sequence folder (docs/sequence_format.md); default: the bundled sample")
      ->check(CLI::ExistingDirectory);
  cmd->add_option("--out", o->out, "Output folder (default: out/<sequence name>)");
  auto* config =
      cmd->add_option("--config", o->config, "Configuration file (JSON, docs/training.md)")->check(CLI::ExistingFile);
  cmd->add_option("--profile", o->profile,
                  "Built-in configuration: paper, released, fast or fast_grasp (default: fast for the bundled sample, "
                  "else paper)")
      ->excludes(config);
  cmd->add_flag("--resume", o->resume, "Continue the run in --out from its last checkpoints");
  cmd->add_flag("--print-config", o->print_config, "Print the effective configuration as JSON and exit");
  cmd->add_flag("--quiet", o->quiet, "No progress lines (the log file in --out still has them)");
  cmd->add_option("--models", o->models, "Folder holding the hand models <name>_right and <name>_left")
      ->envname("HANDSPLAT_MODELS")
      ->capture_default_str();
  cmd->add_option("--lpips", o->lpips, "LPIPS-VGG weights folder (docs/lpips.md); default $HANDSPLAT_LPIPS_WEIGHTS");
  cmd->add_option("--device", global.device, "OpenCL device: P:D or part of its name")->envname("HANDSPLAT_DEVICE");
  cmd->callback([o, &global, &action] {
    action = [o, &global] {
      const bool sample = o->sequence.empty();
      const std::filesystem::path seq =
          sample ? std::filesystem::path(kSampleSequence) : std::filesystem::path(o->sequence);
      std::filesystem::path name = std::filesystem::absolute(seq).lexically_normal();
      if (name.filename().empty()) name = name.parent_path();
      const std::filesystem::path out =
          o->out.empty() ? std::filesystem::path("out") / name.filename() : std::filesystem::path(o->out);
      train::TrainConfig cfg;
      if (!o->config.empty()) {
        cfg = train::load_config(o->config);
      } else if (!o->profile.empty()) {
        try {
          cfg = train::profile_config(o->profile);
        } catch (const std::invalid_argument& e) {
          throw std::runtime_error(fmt::format("--profile: {}", e.what()));
        }
      } else if (o->resume && std::filesystem::exists(out / "config.json")) {
        cfg = train::load_config(out / "config.json");  // continue with what the interrupted run used
      } else {
        cfg = train::profile_config(sample ? "fast" : "paper");
      }
      if (o->print_config) {
        std::cout << train::to_json(cfg).dump(2) << "\n";
        return 0;
      }
      if (sample && !std::filesystem::exists(seq / "sequence.json"))
        throw std::runtime_error(fmt::format(
            "{}: the bundled sample is missing (run from the repository root, or give SEQ_DIR)", seq.string()));
      train::ReconstructOptions ro;
      ro.sequence_dir = seq;
      ro.out_dir = out;
      ro.models_dir = o->models;
      ro.lpips_dir = o->lpips;
      ro.config = cfg;
      ro.resume = o->resume;
      ro.device = global.device;
      ro.quiet = o->quiet;
      ro.stop = &g_stop;
      std::signal(SIGINT, on_interrupt);
      try {
        train::reconstruct(ro);
        fmt::print("Look at it in the browser: handsplat view {}\n", out.string());
      } catch (const train::Interrupted& e) {
        fmt::print(stderr, "handsplat: interrupted: {}\nContinue with: handsplat reconstruct {} --out {} --resume\n",
                   e.what(), seq.string(), out.string());
        return 130;
      }
      return 0;
    };
  });
}

}  // namespace handsplat::cli
