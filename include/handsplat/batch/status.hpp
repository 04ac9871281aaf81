// What a batch leaves under its output root besides each run's own files: ROOT/batch.json (the set of
// sequences, so `handsplat report` knows which are missing) and ROOT/<name>/status.json (the state of
// one sequence: running, done, failed with its error, or interrupted; attempts, wall time, metrics per
// stage). Both written atomically. Partners: host/batch/status.cpp, batch/runner.hpp, batch/report.hpp.
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "handsplat/batch/manifest.hpp"

namespace handsplat::batch {

inline constexpr const char* kBatchFile = "batch.json";
inline constexpr const char* kStatusFile = "status.json";
inline constexpr const char* kBatchFormat = "handsplat-batch";
inline constexpr const char* kStatusFormat = "handsplat-batch-status";

// kRunning is also what a task killed outright (SIGKILL, a lost node) leaves behind: unfinished.
enum class State { kRunning, kDone, kFailed, kInterrupted };
const char* state_name(State state);  // "running", "done", "failed", "interrupted"

struct SequenceStatus {
  std::string name;
  std::filesystem::path sequence;
  std::filesystem::path ground_truth;  // empty: the sequence's own
  State state = State::kRunning;
  std::string error;              // failed or interrupted: why
  int attempts = 0;               // runs of this sequence that started, this one included
  double wall_seconds = 0.0;      // summed over the attempts
  std::string started, finished;  // UTC, ISO 8601, of the latest attempt
  std::string host;               // where the latest attempt ran
  // Stage ("initial", "single", "joint") -> HOLD's metrics (eval::to_json without frames); null: no truth.
  nlohmann::json metrics;
};

nlohmann::json to_json(const SequenceStatus& status);
// Throws std::runtime_error naming `source` and the field.
SequenceStatus status_from_json(const nlohmann::json& j, const std::string& source);
// dir/status.json, or nullopt when there is none. Throws on a file that is not a valid status.
std::optional<SequenceStatus> read_status(const std::filesystem::path& dir);
void write_status(const std::filesystem::path& dir, const SequenceStatus& status);

// ROOT/batch.json: the manifest's sequences (name, path, ground truth) and where they came from.
struct BatchIndex {
  std::filesystem::path manifest;
  std::string base;
  std::vector<std::string> names;
};
void write_batch_index(const std::filesystem::path& root, const Manifest& manifest);
// nullopt when ROOT has no batch.json.
std::optional<BatchIndex> read_batch_index(const std::filesystem::path& root);

std::string utc_now();  // "2024-05-01T12:34:56Z"

}  // namespace handsplat::batch
