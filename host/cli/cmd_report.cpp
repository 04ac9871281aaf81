// `handsplat report ROOT [--json OUT] [--markdown OUT]`: the table of a batch's output root (per
// sequence and stage CD_h, CD, F5, F10, MPJPE and wall time, means over the set, unfinished and failed
// sequences), printed as Markdown. Partners: include/handsplat/batch/report.hpp, docs/batch.md.
#include <fmt/format.h>

#include <memory>

#include "commands.hpp"
#include "handsplat/batch/report.hpp"
#include "handsplat/io/atomic_file.hpp"

namespace handsplat::cli {

namespace {

struct ReportCliOptions {
  std::string root;
  std::string json;
  std::string markdown;
};

}  // namespace

void register_report(CLI::App& app, GlobalOptions& /*global*/, Action& action) {
  auto o = std::make_shared<ReportCliOptions>();
  auto* cmd =
      app.add_subcommand("report", "Tabulate a batch's output root: metrics per sequence and stage, means, failures");
  cmd->add_option("ROOT", o->root, "Output root of `handsplat batch`")->required()->check(CLI::ExistingDirectory);
  cmd->add_option("--json", o->json, "Also write the report as JSON to this file");
  cmd->add_option("--markdown", o->markdown, "Also write the Markdown tables to this file");
  cmd->callback([o, &action] {
    action = [o] {
      const batch::BatchReport r = batch::build_report(o->root);
      const std::string md = batch::format_markdown(r);
      fmt::print("{}", md);
      if (!o->json.empty()) io::write_file_atomically(o->json, batch::to_json(r).dump(2) + "\n");
      if (!o->markdown.empty()) io::write_file_atomically(o->markdown, md);
      return 0;
    };
  });
}

}  // namespace handsplat::cli
