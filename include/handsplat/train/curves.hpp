// Training curves: the loss terms each stage logs per iteration, kept in memory, saved as a long-format CSV
// (read back on --resume) and drawn as a PNG with one log-scale panel per series.
// Partners: host/train/curves.cpp, tests/train/test_curves.cpp.
#pragma once

#include <filesystem>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

namespace handsplat::train {

// One logged iteration of one series (a series is a stage plus an agent: "single/right", "single/left",
// "single/object", "joint").
struct CurveRow {
  std::string series;
  int iteration = 0;   // within its stage
  double seconds = 0;  // wall time since the run started
  // Loss terms by name, e.g. {"total", ..}, {"ssim", ..}, {"mask", ..}; the CSV keeps their order.
  std::vector<std::pair<std::string, double>> terms;

  bool operator==(const CurveRow&) const = default;
};

inline constexpr int kCurvePlotWidth = 1200;
inline constexpr int kCurvePlotHeight = 800;

class CurveLog {
 public:
  CurveLog() = default;
  // Copies take the source's lock; the mutex itself is not copied.
  CurveLog(const CurveLog& other);
  CurveLog& operator=(const CurveLog& other);

  // Thread-safe: the three stage-1 jobs log concurrently. Series and term names go into the CSV unquoted, so
  // an empty name or one holding a comma, CR or LF throws std::invalid_argument. A row without terms has no
  // CSV line and so does not come back from read_csv.
  void add(CurveRow row);
  std::vector<CurveRow> rows() const;  // a copy, in insertion order
  void clear();

  // Long format: header "series,iteration,seconds,term,value", then one line per (row, term) in insertion
  // order. Numbers are written with the shortest text that parses back to the same double (exact round
  // trip, "0.5" stays "0.5"; inf and nan are written as such). Written atomically.
  void write_csv(const std::filesystem::path& path) const;
  // Reads write_csv's output: consecutive lines with the same series, iteration and seconds form one row (a
  // term name repeating starts a new row). Blank lines and CRLF endings are accepted. Throws
  // std::runtime_error "<file>:<line>: ..." for a missing or unreadable file, a wrong header, or a malformed
  // line (field count, number syntax, names add() would reject).
  static CurveLog read_csv(const std::filesystem::path& path);

  // kCurvePlotWidth x kCurvePlotHeight PNG on white: a grid with one panel per series (in order of first
  // appearance), x = iteration, y = log10 of each term's value (values <= 0 or not finite are skipped and
  // break the line), one colour per term name shared across panels, a legend, numbered axis ticks and a
  // title per panel. An empty log gives a plot saying "no data". Written atomically.
  void write_plot_png(const std::filesystem::path& path) const;

 private:
  mutable std::mutex mutex_;
  std::vector<CurveRow> rows_;
};

}  // namespace handsplat::train
