// `handsplat evaluate`: HOLD's metrics (CD_h, CD, F5/F10, MPJPE) of a reconstruction folder or of a
// sequence's initial estimate against the sequence's ground truth; prints a table, optionally writes JSON.
// Partners: eval/prediction.hpp (folders, geometry), eval/evaluation.hpp (metrics), docs/evaluation.md.
#include <fmt/format.h>

#include <memory>
#include <string>

#include "commands.hpp"
#include "handsplat/eval/prediction.hpp"

namespace handsplat::cli {

namespace {

struct EvaluateOptions {
  std::string prediction;
  std::string sequence;
  std::string json;
  std::string models = "data/models";
  bool initial = false;
};

}  // namespace

void register_evaluate(CLI::App& app, GlobalOptions& /*global*/, Action& action) {
  auto opts = std::make_shared<EvaluateOptions>();
  auto* cmd = app.add_subcommand(
      "evaluate", "Score a reconstruction (or the initial estimate) against the ground truth: CD_h, CD, F5/F10, MPJPE");
  auto* pred = cmd->add_option("PRED_DIR", opts->prediction, "Reconstruction output folder (prediction.json + PLY)")
                   ->check(CLI::ExistingDirectory);
  cmd->add_option("--gt", opts->sequence, "Sequence folder with ground truth")
      ->required()
      ->check(CLI::ExistingDirectory);
  auto* initial = cmd->add_flag("--initial", opts->initial, "Evaluate the sequence's own initial estimate instead");
  cmd->add_option("--json", opts->json, "Also write the scores as JSON to this file");
  cmd->add_option("--models", opts->models, "Folder holding the hand models <name>_right and <name>_left")
      ->envname("HANDSPLAT_MODELS")
      ->capture_default_str();
  pred->excludes(initial);
  cmd->callback([opts, &action] {
    if (opts->prediction.empty() && !opts->initial)
      throw CLI::ValidationError("evaluate", "give a PRED_DIR to evaluate, or --initial for the initial estimate");
    action = [opts] {
      const eval::Evaluation ev =
          opts->initial ? eval::evaluate_initial_estimate(opts->sequence, opts->models)
                        : eval::evaluate_prediction_folder(opts->prediction, opts->sequence, opts->models);
      const std::string title =
          opts->initial ? fmt::format("Initial estimate of {} against its ground truth", opts->sequence)
                        : fmt::format("{} against the ground truth of {}", opts->prediction, opts->sequence);
      fmt::print("{}", eval::format_table(ev, title));
      if (!opts->json.empty()) {
        eval::write_evaluation_json(opts->json, ev);
        fmt::print("Wrote {}\n", opts->json);
      }
      return 0;
    };
  });
}

}  // namespace handsplat::cli
