// Training curves: the thread-safe row log, its long-format CSV (write and strict read-back for --resume) and
// the PNG plot (a grid of log-scale panels drawn with OpenCV). Partners: include/handsplat/train/curves.hpp,
// tests/train/test_curves.cpp.
#include "handsplat/train/curves.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <fstream>
#include <map>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <string_view>

#include "handsplat/io/atomic_file.hpp"
#include "handsplat/io/image_codec.hpp"

namespace handsplat::train {
namespace {

namespace fs = std::filesystem;

constexpr std::string_view kCsvHeader = "series,iteration,seconds,term,value";

// Empty when `name` can go into the CSV unquoted, otherwise what is wrong with it.
std::string name_problem(std::string_view name) {
  if (name.empty()) return "is empty";
  if (name.find_first_of(",\r\n") != std::string_view::npos) return "holds a comma or line break";
  return {};
}

std::runtime_error line_error(const fs::path& path, int line_no, const std::string& what) {
  return std::runtime_error(fmt::format("{}:{}: {}", path.string(), line_no, what));
}

// from_chars rather than strtod/stod: locale-independent, no leading spaces, and the whole field must parse.
template <typename T>
bool parse_number(std::string_view text, T& value) {
  const char* end = text.data() + text.size();
  const auto [ptr, ec] = std::from_chars(text.data(), end, value);
  return ec == std::errc() && ptr == end && !text.empty();
}

// ---- plot -------------------------------------------------------------------------------------------------

const cv::Scalar kWhite(255, 255, 255);
const cv::Scalar kBlack(0, 0, 0);
const cv::Scalar kAxisGrey(90, 90, 90);
const cv::Scalar kGridGrey(225, 225, 225);
constexpr int kFont = cv::FONT_HERSHEY_SIMPLEX;
constexpr double kTickScale = 0.4;
constexpr double kTitleScale = 0.55;

// Matplotlib's tab10 in BGR: distinct on white and for the common colour-vision deficiencies.
const cv::Scalar kPalette[] = {{180, 119, 31}, {14, 127, 255},  {44, 160, 44},   {40, 39, 214},  {189, 103, 148},
                               {75, 86, 140},  {194, 119, 227}, {127, 127, 127}, {34, 189, 188}, {207, 190, 23}};

struct Tick {
  double at;  // in axis units (iteration, or log10 of the value)
  std::string label;
};

// 1, 2 or 5 times a power of ten, so that `range` holds about `target` steps.
double nice_step(double range, int target) {
  const double raw = range / target;
  const double magnitude = std::pow(10.0, std::floor(std::log10(raw)));
  const double norm = raw / magnitude;
  return (norm < 1.5 ? 1 : norm < 3 ? 2 : norm < 7 ? 5 : 10) * magnitude;
}

// `min_step` keeps iteration ticks on whole numbers when only a few iterations are logged.
std::vector<Tick> linear_ticks(double lo, double hi, double min_step = 0) {
  const double step = std::max(min_step, nice_step(hi - lo, 5));
  std::vector<Tick> ticks;
  for (double t = std::ceil(lo / step) * step; t <= hi + step * 1e-9; t += step) {
    ticks.push_back({t, fmt::format("{:g}", std::abs(t) < step * 1e-9 ? 0.0 : t)});
  }
  return ticks;
}

// Ticks for a log10 axis spanning [lo, hi] (log10 units): decades, plus 2x and 5x when few decades are
// visible; linear ticks in value space (placed at their logs) when the span is under a decade.
std::vector<Tick> log_ticks(double lo, double hi) {
  const int first = static_cast<int>(std::floor(lo));
  const int last = static_cast<int>(std::ceil(hi));
  const int decade_step = std::max(1, (last - first) / 6);
  const bool with_minor = last - first <= 3;
  std::vector<Tick> ticks;
  for (int k = first; k <= last; k += decade_step) {
    for (double mantissa : {1.0, 2.0, 5.0}) {
      if (mantissa != 1.0 && !with_minor) continue;
      const double at = k + std::log10(mantissa);
      if (at >= lo && at <= hi) ticks.push_back({at, fmt::format("{:g}", mantissa * std::pow(10.0, k))});
    }
  }
  if (ticks.size() >= 2) return ticks;
  ticks.clear();
  for (const Tick& t : linear_ticks(std::pow(10.0, lo), std::pow(10.0, hi))) {
    if (t.at > 0) ticks.push_back({std::log10(t.at), fmt::format("{:.3g}", t.at)});
  }
  return ticks;
}

void put_text(cv::Mat& img, const std::string& text, cv::Point org, double scale, const cv::Scalar& colour) {
  cv::putText(img, text, org, kFont, scale, colour, 1, cv::LINE_AA);
}

cv::Size text_size(const std::string& text, double scale) {
  int baseline = 0;
  return cv::getTextSize(text, kFont, scale, 1, &baseline);
}

// One term's points in a panel, already in axis units; NaN y marks a value the log axis cannot show.
struct Curve {
  std::string term;
  cv::Scalar colour;
  std::vector<cv::Point2d> points;
};

void draw_panel(cv::Mat& img, const cv::Rect& cell, const std::string& title, const std::vector<Curve>& curves) {
  const cv::Size title_size = text_size(title, kTitleScale);
  put_text(img, title, {cell.x + (cell.width - title_size.width) / 2, cell.y + 8 + title_size.height}, kTitleScale,
           kBlack);
  const cv::Rect area(cell.x + 70, cell.y + 32, cell.width - 70 - 18, cell.height - 32 - 42);

  double x_lo = INFINITY, x_hi = -INFINITY, y_lo = INFINITY, y_hi = -INFINITY;
  for (const Curve& c : curves) {
    for (const cv::Point2d& p : c.points) {
      x_lo = std::min(x_lo, p.x);
      x_hi = std::max(x_hi, p.x);
      if (std::isnan(p.y)) continue;
      y_lo = std::min(y_lo, p.y);
      y_hi = std::max(y_hi, p.y);
    }
  }
  cv::rectangle(img, area, kAxisGrey, 1);
  if (!(y_lo <= y_hi)) {
    put_text(img, "no positive values", {area.x + 10, area.y + area.height / 2}, kTitleScale, kAxisGrey);
    return;
  }
  // A single iteration or a flat curve still needs a non-zero span to map onto pixels.
  if (x_hi - x_lo < 1) {
    x_lo -= 0.5;
    x_hi += 0.5;
  }
  if (y_hi - y_lo < 1e-3) {
    y_lo -= 0.5;
    y_hi += 0.5;
  }
  const double pad = 0.05 * (y_hi - y_lo);
  y_lo -= pad;
  y_hi += pad;
  const auto to_pixel = [&](cv::Point2d p) {
    return cv::Point(static_cast<int>(std::lround(area.x + (p.x - x_lo) / (x_hi - x_lo) * (area.width - 1))),
                     static_cast<int>(std::lround(area.br().y - 1 - (p.y - y_lo) / (y_hi - y_lo) * (area.height - 1))));
  };

  for (const Tick& t : linear_ticks(x_lo, x_hi, 1.0)) {
    const int x = to_pixel({t.at, y_lo}).x;
    cv::line(img, {x, area.y + 1}, {x, area.br().y - 2}, kGridGrey, 1);
    cv::line(img, {x, area.br().y}, {x, area.br().y + 4}, kAxisGrey, 1);
    const cv::Size s = text_size(t.label, kTickScale);
    put_text(img, t.label, {x - s.width / 2, area.br().y + 8 + s.height}, kTickScale, kBlack);
  }
  for (const Tick& t : log_ticks(y_lo, y_hi)) {
    const int y = to_pixel({x_lo, t.at}).y;
    cv::line(img, {area.x + 1, y}, {area.br().x - 2, y}, kGridGrey, 1);
    cv::line(img, {area.x - 4, y}, {area.x, y}, kAxisGrey, 1);
    const cv::Size s = text_size(t.label, kTickScale);
    put_text(img, t.label, {area.x - 7 - s.width, y + s.height / 2}, kTickScale, kBlack);
  }
  const cv::Size axis_label = text_size("iteration", kTickScale);
  put_text(img, "iteration", {area.x + (area.width - axis_label.width) / 2, cell.br().y - 6}, kTickScale, kAxisGrey);
  cv::rectangle(img, area, kAxisGrey, 1);  // again, over the grid lines

  for (const Curve& c : curves) {
    // A skipped value breaks the line, so a gap shows where the log axis could not plot the term.
    std::vector<std::vector<cv::Point>> segments(1);
    for (const cv::Point2d& p : c.points) {
      if (std::isnan(p.y)) {
        if (!segments.back().empty()) segments.emplace_back();
        continue;
      }
      segments.back().push_back(to_pixel(p));
    }
    for (const auto& segment : segments) {
      if (segment.size() == 1) cv::circle(img, segment[0], 3, c.colour, cv::FILLED, cv::LINE_AA);
    }
    cv::polylines(img, segments, false, c.colour, 2, cv::LINE_AA);
  }

  // Legend in the top-right corner on a white box, so curves under it do not hide the names.
  int legend_width = 0;
  for (const Curve& c : curves) legend_width = std::max(legend_width, text_size(c.term, kTickScale).width);
  const int row_height = 16;
  const cv::Rect box(area.br().x - legend_width - 42, area.y + 6, legend_width + 36,
                     row_height * static_cast<int>(curves.size()) + 6);
  cv::rectangle(img, box, kWhite, cv::FILLED);
  cv::rectangle(img, box, kAxisGrey, 1);
  for (size_t i = 0; i < curves.size(); ++i) {
    const int y = box.y + 3 + row_height * static_cast<int>(i) + row_height / 2;
    cv::line(img, {box.x + 6, y}, {box.x + 24, y}, curves[i].colour, 2, cv::LINE_AA);
    put_text(img, curves[i].term, {box.x + 30, y + 4}, kTickScale, kBlack);
  }
}

cv::Mat draw_plot(const std::vector<CurveRow>& rows) {
  cv::Mat img(kCurvePlotHeight, kCurvePlotWidth, CV_8UC3, kWhite);
  if (rows.empty()) {
    const cv::Size s = text_size("no data", 2.0);
    cv::putText(img, "no data", {(img.cols - s.width) / 2, (img.rows + s.height) / 2}, kFont, 2.0, kAxisGrey, 2,
                cv::LINE_AA);
    return img;
  }
  // Series and term names in order of first appearance; a term keeps one colour in every panel.
  std::vector<std::string> series;
  std::map<std::string, size_t> series_index, term_index;
  std::vector<std::vector<Curve>> panels;
  for (const CurveRow& row : rows) {
    auto [s, new_series] = series_index.try_emplace(row.series, series.size());
    if (new_series) {
      series.push_back(row.series);
      panels.emplace_back();
    }
    std::vector<Curve>& curves = panels[s->second];
    for (const auto& [term, value] : row.terms) {
      auto [t, new_term] = term_index.try_emplace(term, term_index.size());
      auto curve = std::find_if(curves.begin(), curves.end(), [&](const Curve& c) { return c.term == term; });
      if (curve == curves.end()) {
        curves.push_back({term, kPalette[t->second % std::size(kPalette)], {}});
        curve = curves.end() - 1;
      }
      const bool plottable = std::isfinite(value) && value > 0;
      curve->points.push_back({static_cast<double>(row.iteration), plottable ? std::log10(value) : NAN});
    }
  }
  const int n = static_cast<int>(series.size());
  const int cols = static_cast<int>(std::ceil(std::sqrt(static_cast<double>(n))));
  const int grid_rows = (n + cols - 1) / cols;
  for (int i = 0; i < n; ++i) {
    const int c = i % cols, r = i / cols;
    const cv::Rect cell(c * kCurvePlotWidth / cols, r * kCurvePlotHeight / grid_rows, kCurvePlotWidth / cols,
                        kCurvePlotHeight / grid_rows);
    draw_panel(img, cell, series[static_cast<size_t>(i)], panels[static_cast<size_t>(i)]);
  }
  return img;
}

}  // namespace

CurveLog::CurveLog(const CurveLog& other) : rows_(other.rows()) {}

CurveLog& CurveLog::operator=(const CurveLog& other) {
  if (this != &other) {
    std::vector<CurveRow> copy = other.rows();  // never hold both locks: no lock-order deadlock
    const std::lock_guard lock(mutex_);
    rows_ = std::move(copy);
  }
  return *this;
}

void CurveLog::add(CurveRow row) {
  if (const std::string why = name_problem(row.series); !why.empty()) {
    throw std::invalid_argument(fmt::format("curve series name '{}' {}", row.series, why));
  }
  for (const auto& [term, value] : row.terms) {
    if (const std::string why = name_problem(term); !why.empty()) {
      throw std::invalid_argument(fmt::format("curve term name '{}' in series '{}' {}", term, row.series, why));
    }
  }
  const std::lock_guard lock(mutex_);
  rows_.push_back(std::move(row));
}

std::vector<CurveRow> CurveLog::rows() const {
  const std::lock_guard lock(mutex_);
  return rows_;
}

void CurveLog::clear() {
  const std::lock_guard lock(mutex_);
  rows_.clear();
}

void CurveLog::write_csv(const fs::path& path) const {
  const std::vector<CurveRow> snapshot = rows();  // format outside the lock; the trainers keep logging
  fmt::memory_buffer out;
  fmt::format_to(std::back_inserter(out), "{}\n", kCsvHeader);
  for (const CurveRow& row : snapshot) {
    for (const auto& [term, value] : row.terms) {
      // "{}" is fmt's shortest round-trip form: exact for every double, as short as "%g" for tidy values.
      fmt::format_to(std::back_inserter(out), "{},{},{},{},{}\n", row.series, row.iteration, row.seconds, term, value);
    }
  }
  io::write_file_atomically(path, std::string_view(out.data(), out.size()));
}

CurveLog CurveLog::read_csv(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(fmt::format("{}: cannot open curve CSV for reading", path.string()));
  CurveLog log;
  CurveRow row;
  std::string row_seconds;  // compared as text: the same row's lines carry the same characters
  const auto flush = [&] {
    if (!row.terms.empty()) log.rows_.push_back(std::move(row));
    row = CurveRow{};
  };
  std::string line;
  int line_no = 0;
  bool header_seen = false;
  while (std::getline(in, line)) {
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty()) continue;
    if (!header_seen) {
      if (line != kCsvHeader) {
        throw line_error(path, line_no, fmt::format("header '{}', expected '{}'", line, kCsvHeader));
      }
      header_seen = true;
      continue;
    }
    std::vector<std::string_view> fields;
    for (size_t start = 0;;) {
      const size_t comma = line.find(',', start);
      fields.emplace_back(std::string_view(line).substr(start, comma - start));
      if (comma == std::string::npos) break;
      start = comma + 1;
    }
    if (fields.size() != 5) {
      throw line_error(path, line_no,
                       fmt::format("{} fields in '{}', expected 5 ({})", fields.size(), line, kCsvHeader));
    }
    const std::string_view series = fields[0], term = fields[3];
    int iteration = 0;
    double seconds = 0, value = 0;
    if (const std::string why = name_problem(series); !why.empty()) {
      throw line_error(path, line_no, fmt::format("series name {}", why));
    }
    if (const std::string why = name_problem(term); !why.empty()) {
      throw line_error(path, line_no, fmt::format("term name {}", why));
    }
    if (!parse_number(fields[1], iteration)) {
      throw line_error(path, line_no, fmt::format("iteration '{}', expected an integer", fields[1]));
    }
    if (!parse_number(fields[2], seconds)) {
      throw line_error(path, line_no, fmt::format("seconds '{}', expected a number", fields[2]));
    }
    if (!parse_number(fields[4], value)) {
      throw line_error(path, line_no, fmt::format("value '{}', expected a number", fields[4]));
    }
    const bool repeated_term =
        std::any_of(row.terms.begin(), row.terms.end(), [&](const auto& t) { return t.first == term; });
    if (row.series != series || row.iteration != iteration || row_seconds != fields[2] || repeated_term) {
      flush();
      row.series = series;
      row.iteration = iteration;
      row.seconds = seconds;
      row_seconds = fields[2];
    }
    row.terms.emplace_back(std::string(term), value);
  }
  if (in.bad()) throw std::runtime_error(fmt::format("{}: read failed after line {}", path.string(), line_no));
  if (!header_seen) {
    throw std::runtime_error(fmt::format("{}: empty file, expected the header '{}'", path.string(), kCsvHeader));
  }
  flush();
  return log;
}

void CurveLog::write_plot_png(const fs::path& path) const {
  const cv::Mat img = draw_plot(rows());
  std::vector<unsigned char> png;
  if (!io::imencode(".png", img, png)) {
    throw std::runtime_error(fmt::format("{}: PNG encoding of the curve plot failed", path.string()));
  }
  io::write_file_atomically(path, std::string_view(reinterpret_cast<const char*>(png.data()), png.size()));
}

}  // namespace handsplat::train
