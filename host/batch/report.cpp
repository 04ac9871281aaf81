// The batch report: status files gathered, means over the set, JSON and Markdown. Partners:
// include/handsplat/batch/report.hpp, batch/status.hpp.
#include "handsplat/batch/report.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <map>
#include <set>
#include <stdexcept>

#include "handsplat/batch/status.hpp"

namespace handsplat::batch {

namespace fs = std::filesystem;

namespace {

std::optional<double> number_at(const nlohmann::json& metrics, const std::string& stage, const std::string& metric) {
  if (!metrics.is_object() || !metrics.contains(stage) || !metrics[stage].is_object()) return std::nullopt;
  const auto& s = metrics[stage];
  if (!s.contains(metric) || !s[metric].is_number()) return std::nullopt;
  return s[metric].get<double>();
}

nlohmann::json value_or_null(const std::optional<double>& v) { return v ? nlohmann::json(*v) : nlohmann::json(); }

nlohmann::json mean_json(const MeanValue& m) { return {{"mean", value_or_null(m.mean)}, {"count", m.count}}; }

struct Column {
  std::string metric, header;
  int decimals;
};
const std::vector<Column> kColumns = {{"cd_h", "CD_h (cm²)", 2},
                                      {"cd", "CD (cm²)", 2},
                                      {"f5", "F5 (%)", 1},
                                      {"f10", "F10 (%)", 1},
                                      {"mpjpe", "MPJPE (mm)", 2}};
const std::map<std::string, std::string> kStageTitles = {{"joint", "After stage 2 (joint): the result"},
                                                         {"single", "After stage 1 (single)"},
                                                         {"initial", "Initial estimate"}};

std::string cell(const std::optional<double>& v, int decimals) {
  return v ? fmt::format("{:.{}f}", *v, decimals) : std::string("–");
}

}  // namespace

int BatchReport::count(const std::string& state) const {
  int n = 0;
  for (const auto& s : sequences) n += s.state == state;
  return n;
}

BatchReport build_report(const fs::path& root) {
  if (!fs::is_directory(root)) throw std::runtime_error(fmt::format("{}: not a folder", root.string()));
  BatchReport r;
  r.root = root;
  std::vector<std::string> names;
  std::set<std::string> listed;
  if (const auto index = read_batch_index(root)) {
    r.base = index->base;
    names = index->names;
    listed.insert(names.begin(), names.end());
  }
  // Folders with a status of their own but not in batch.json (an earlier manifest) are reported too.
  std::vector<std::string> extra;
  for (const auto& e : fs::directory_iterator(root))
    if (e.is_directory() && fs::exists(e.path() / kStatusFile) && !listed.count(e.path().filename().string()))
      extra.push_back(e.path().filename().string());
  std::sort(extra.begin(), extra.end());
  names.insert(names.end(), extra.begin(), extra.end());
  if (names.empty())
    throw std::runtime_error(fmt::format("{}: no {} and no <name>/{}: not the output root of `handsplat batch`",
                                         root.string(), kBatchFile, kStatusFile));

  for (const auto& name : names) {
    SequenceReport sr;
    sr.name = name;
    std::optional<SequenceStatus> st;
    try {
      st = read_status(root / name);
    } catch (const std::exception& e) {
      sr.state = "unreadable";
      sr.error = e.what();
    }
    if (st) {
      sr.state = state_name(st->state);
      sr.error = st->error;
      sr.attempts = st->attempts;
      sr.wall_seconds = st->wall_seconds;
      sr.metrics = st->metrics;
    } else if (sr.state.empty()) {
      sr.state = "missing";
    }
    r.sequences.push_back(sr);
  }

  // Means over the finished sequences only: a failed one has no result to average.
  for (const auto& stage : kReportStages)
    for (const auto& metric : kReportMetrics) {
      double sum = 0;
      int n = 0;
      for (const auto& s : r.sequences)
        if (s.state == "done")
          if (const auto v = number_at(s.metrics, stage, metric)) sum += *v, ++n;
      r.means[stage][metric] = MeanValue{n ? std::optional<double>(sum / n) : std::nullopt, n};
    }
  double sum = 0;
  int n = 0;
  for (const auto& s : r.sequences)
    if (s.state == "done" && s.wall_seconds) sum += *s.wall_seconds, ++n;
  r.wall_seconds = MeanValue{n ? std::optional<double>(sum / n) : std::nullopt, n};
  return r;
}

nlohmann::json to_json(const BatchReport& r) {
  nlohmann::json seqs = nlohmann::json::array();
  nlohmann::json by_state = nlohmann::json::object();
  for (const auto& s : r.sequences) {
    nlohmann::json metrics = nlohmann::json::object();
    for (const auto& stage : kReportStages)
      for (const auto& metric : kReportMetrics)
        metrics[stage][metric] = value_or_null(number_at(s.metrics, stage, metric));
    seqs.push_back({{"name", s.name},
                    {"state", s.state},
                    {"error", s.error.empty() ? nlohmann::json() : nlohmann::json(s.error)},
                    {"attempts", s.attempts},
                    {"wall_seconds", value_or_null(s.wall_seconds)},
                    {"metrics", s.state == "done" ? metrics : nlohmann::json()}});
    by_state[s.state].push_back(s.name);
  }
  nlohmann::json means = nlohmann::json::object();
  for (const auto& [stage, ms] : r.means)
    for (const auto& [metric, m] : ms) means[stage][metric] = mean_json(m);
  return {{"format", kReportFormat},
          {"version", 1},
          {"root", fs::absolute(r.root).lexically_normal().string()},
          {"base", r.base},
          {"stages", kReportStages},
          {"sequences", seqs},
          {"means", means},
          {"wall_seconds", mean_json(r.wall_seconds)},
          {"by_state", by_state}};
}

std::string format_markdown(const BatchReport& r) {
  std::string out = fmt::format("# Batch report: {}\n\n", r.root.string());
  std::string counts;
  for (const char* state : {"done", "failed", "interrupted", "running", "missing", "unreadable"})
    if (const int n = r.count(state)) counts += fmt::format("{}{} {}", counts.empty() ? "" : ", ", n, state);
  out += fmt::format("{} sequences: {}.", r.sequences.size(), counts);
  if (!r.base.empty()) out += fmt::format(" Base configuration: {}.", r.base);
  out += " Means are over the done sequences that have the value (n in brackets where fewer).\n";

  for (auto it = kReportStages.rbegin(); it != kReportStages.rend(); ++it) {
    const std::string& stage = *it;
    out += fmt::format("\n## {}\n\n| sequence |", kStageTitles.at(stage));
    for (const auto& c : kColumns) out += fmt::format(" {} |", c.header);
    out += " wall (s) |\n|---|";
    for (size_t c = 0; c <= kColumns.size(); ++c) out += "---:|";
    out += "\n";
    int done = 0;
    for (const auto& s : r.sequences) {
      if (s.state != "done") continue;
      ++done;
      out += fmt::format("| {} |", s.name);
      // fmt rather than " " + ... + " |": GCC 12 warns falsely (-Wrestrict) on the concatenation.
      for (const auto& c : kColumns)
        out += fmt::format(" {} |", cell(number_at(s.metrics, stage, c.metric), c.decimals));
      out += fmt::format(" {} |\n", cell(s.wall_seconds, 1));
    }
    out += fmt::format("| **mean** ({}) |", done);
    for (const auto& c : kColumns) {
      const MeanValue& m = r.means.at(stage).at(c.metric);
      out +=
          fmt::format(" **{}**{} |", cell(m.mean, c.decimals), m.count < done ? fmt::format(" (n {})", m.count) : "");
    }
    out += fmt::format(" **{}** |\n", cell(r.wall_seconds.mean, 1));
  }

  bool header = false;
  for (const auto& s : r.sequences) {
    if (s.state == "done") continue;
    if (!header) out += "\n## Not finished\n\n| sequence | state | attempts | error |\n|---|---|---:|---|\n";
    header = true;
    std::string error = s.error;
    for (auto& ch : error)
      if (ch == '\n' || ch == '|') ch = ' ';  // one table row
    out += fmt::format("| {} | {} | {} | {} |\n", s.name, s.state, s.attempts, error.empty() ? "–" : error);
  }
  return out;
}

}  // namespace handsplat::batch
