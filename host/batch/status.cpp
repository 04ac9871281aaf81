// batch.json and status.json: writing, reading and checking them. Partners: include/handsplat/batch/status.hpp.
#include "handsplat/batch/status.hpp"

#include <fmt/format.h>
#include <unistd.h>

#include <ctime>
#include <fstream>
#include <stdexcept>

#include "handsplat/io/atomic_file.hpp"

namespace handsplat::batch {

namespace fs = std::filesystem;

namespace {

nlohmann::json read_json(const fs::path& file) {
  std::ifstream in(file);
  if (!in) throw std::runtime_error(fmt::format("{}: cannot open", file.string()));
  try {
    return nlohmann::json::parse(in);
  } catch (const nlohmann::json::exception& e) {
    throw std::runtime_error(fmt::format("{}: not valid JSON: {}", file.string(), e.what()));
  }
}

template <class T>
T field(const nlohmann::json& j, const char* key, const std::string& source, const char* expected) {
  if (!j.contains(key)) throw std::runtime_error(fmt::format("{}: no field '{}' ({})", source, key, expected));
  try {
    return j.at(key).get<T>();
  } catch (const nlohmann::json::exception&) {
    throw std::runtime_error(fmt::format("{}: field '{}' is {}, expected {}", source, key, j.at(key).dump(), expected));
  }
}

std::string host_name() {
  char buf[256] = {};
  return gethostname(buf, sizeof buf - 1) == 0 ? std::string(buf) : std::string();
}

}  // namespace

const char* state_name(State s) {
  switch (s) {
    case State::kRunning:
      return "running";
    case State::kDone:
      return "done";
    case State::kFailed:
      return "failed";
    case State::kInterrupted:
      return "interrupted";
  }
  return "?";
}

std::string utc_now() {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

nlohmann::json to_json(const SequenceStatus& s) {
  return {{"format", kStatusFormat},
          {"version", 1},
          {"name", s.name},
          {"sequence", s.sequence.string()},
          {"ground_truth", s.ground_truth.empty() ? nlohmann::json() : nlohmann::json(s.ground_truth.string())},
          {"state", state_name(s.state)},
          {"error", s.error.empty() ? nlohmann::json() : nlohmann::json(s.error)},
          {"attempts", s.attempts},
          {"wall_seconds", s.wall_seconds},
          {"started", s.started},
          {"finished", s.finished.empty() ? nlohmann::json() : nlohmann::json(s.finished)},
          {"host", s.host.empty() ? host_name() : s.host},
          {"metrics", s.metrics}};
}

SequenceStatus status_from_json(const nlohmann::json& j, const std::string& source) {
  if (!j.is_object() || j.value("format", std::string()) != kStatusFormat)
    throw std::runtime_error(
        fmt::format("{}: not a batch status file (expected \"format\": \"{}\")", source, kStatusFormat));
  SequenceStatus s;
  s.name = field<std::string>(j, "name", source, "a string");
  s.sequence = field<std::string>(j, "sequence", source, "a string");
  if (j.contains("ground_truth") && !j["ground_truth"].is_null())
    s.ground_truth = field<std::string>(j, "ground_truth", source, "a string or null");
  const auto state = field<std::string>(j, "state", source, "running, done, failed or interrupted");
  bool known = false;
  for (State c : {State::kRunning, State::kDone, State::kFailed, State::kInterrupted})
    if (state == state_name(c)) s.state = c, known = true;
  if (!known)
    throw std::runtime_error(
        fmt::format("{}: field 'state' is \"{}\", expected running, done, failed or interrupted", source, state));
  if (j.contains("error") && !j["error"].is_null())
    s.error = field<std::string>(j, "error", source, "a string or null");
  s.attempts = field<int>(j, "attempts", source, "an integer");
  s.wall_seconds = field<double>(j, "wall_seconds", source, "a number");
  s.started = j.value("started", std::string());
  if (j.contains("finished") && j["finished"].is_string()) s.finished = j["finished"].get<std::string>();
  s.host = j.value("host", std::string());
  s.metrics = j.contains("metrics") ? j["metrics"] : nlohmann::json();
  if (!s.metrics.is_null() && !s.metrics.is_object())
    throw std::runtime_error(
        fmt::format("{}: field 'metrics' is {}, expected an object or null", source, s.metrics.dump()));
  return s;
}

std::optional<SequenceStatus> read_status(const fs::path& dir) {
  const fs::path file = dir / kStatusFile;
  if (!fs::exists(file)) return std::nullopt;
  return status_from_json(read_json(file), file.string());
}

void write_status(const fs::path& dir, const SequenceStatus& s) {
  fs::create_directories(dir);
  io::write_file_atomically(dir / kStatusFile, to_json(s).dump(2) + "\n");
}

void write_batch_index(const fs::path& root, const Manifest& m) {
  nlohmann::json seqs = nlohmann::json::array();
  for (const auto& s : m.sequences)
    seqs.push_back(
        {{"name", s.name},
         {"path", s.path.string()},
         {"ground_truth", s.ground_truth.empty() ? nlohmann::json() : nlohmann::json(s.ground_truth.string())}});
  const nlohmann::json j = {
      {"format", kBatchFormat},
      {"version", 1},
      {"manifest",
       m.file.empty() ? nlohmann::json() : nlohmann::json(fs::absolute(m.file).lexically_normal().string())},
      {"base", m.base},
      {"sequences", seqs}};
  fs::create_directories(root);
  io::write_file_atomically(root / kBatchFile, j.dump(2) + "\n");
}

std::optional<BatchIndex> read_batch_index(const fs::path& root) {
  const fs::path file = root / kBatchFile;
  if (!fs::exists(file)) return std::nullopt;
  const nlohmann::json j = read_json(file);
  const std::string source = file.string();
  if (!j.is_object() || j.value("format", std::string()) != kBatchFormat)
    throw std::runtime_error(fmt::format("{}: not a batch index (expected \"format\": \"{}\")", source, kBatchFormat));
  BatchIndex b;
  if (j.contains("manifest") && j["manifest"].is_string()) b.manifest = j["manifest"].get<std::string>();
  b.base = j.value("base", std::string());
  if (!j.contains("sequences") || !j["sequences"].is_array())
    throw std::runtime_error(fmt::format("{}: field 'sequences' missing or not an array", source));
  for (size_t i = 0; i < j["sequences"].size(); ++i)
    b.names.push_back(
        field<std::string>(j["sequences"][i], "name", fmt::format("{}: sequences[{}]", source, i), "a string"));
  return b;
}

}  // namespace handsplat::batch
