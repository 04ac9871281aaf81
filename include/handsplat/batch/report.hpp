// `handsplat report ROOT`: what a batch produced, as the challenge tables it: per sequence HOLD's
// metrics after each stage (initial estimate, stage 1, stage 2) and the wall time, their means over
// the sequences that have them, and which sequences are missing, unfinished or failed.
// Partners: host/batch/report.cpp, host/cli/cmd_report.cpp, batch/status.hpp, docs/batch.md.
#pragma once

#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

namespace handsplat::batch {

inline constexpr const char* kReportFormat = "handsplat-batch-report";
// Stages in the order of the run, and the metrics reported for each (names as eval::to_json writes them).
inline const std::vector<std::string> kReportStages = {"initial", "single", "joint"};
inline const std::vector<std::string> kReportMetrics = {"cd_h", "cd", "f5", "f10", "mpjpe"};

struct SequenceReport {
  std::string name;
  std::string state;  // done, failed, interrupted, running, missing (no status.json), unreadable
  std::string error;
  int attempts = 0;
  std::optional<double> wall_seconds;
  nlohmann::json metrics;  // stage -> {metric: value or null}; null when not scored
};

struct MeanValue {
  std::optional<double> mean;  // absent when no sequence has the value
  int count = 0;               // sequences averaged
};

struct BatchReport {
  std::filesystem::path root;
  std::string base;                       // the base configuration, from batch.json
  std::vector<SequenceReport> sequences;  // batch.json's order, then folders with a status.json it lacks
  // stage -> metric -> mean over the done sequences that have it; "wall_seconds" under stage "".
  std::map<std::string, std::map<std::string, MeanValue>> means;
  MeanValue wall_seconds;
  int count(const std::string& state) const;
};

// Reads ROOT/batch.json and every ROOT/<name>/status.json. Throws std::runtime_error when ROOT is no
// batch output (neither batch.json nor any status.json) or a file there is malformed.
BatchReport build_report(const std::filesystem::path& root);

nlohmann::json to_json(const BatchReport& report);
// One table per stage (last stage first: the result), each with a mean row, then the unfinished ones.
std::string format_markdown(const BatchReport& report);

}  // namespace handsplat::batch
