// Tests for the training-curve log (host/train/curves.cpp): concurrent logging, the CSV's exact round trip and
// its strict reader (errors name file and line), and the PNG plot (size, not blank, coloured curves, "no data").
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <map>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <optional>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "handsplat/train/curves.hpp"
#include "support/temp_dir.hpp"

namespace handsplat::train {
namespace {

namespace fs = std::filesystem;

CurveRow make_row(const std::string& series, int iteration) {
  // Values that need all 17 digits (1/3), tiny and large magnitudes, and a non-positive one, so the CSV's
  // number format and the plot's skipping are both exercised.
  const double total = 1.0 / (3.0 + iteration) + 1e-12 * iteration;
  return {series,
          iteration,
          0.001 * iteration + 1.0 / 7.0,
          {{"total", total},
           {"ssim", 0.1 * std::exp(-0.01 * iteration)},
           {"mask", 12345.678901234567 / (1 + iteration)},
           {"reg", iteration % 50 == 0 ? 0.0 : 1e-9 * iteration}}};
}

class CurvesTest : public ::testing::Test {
 protected:
  void SetUp() override {
    tmp_.emplace(handsplat::test::TempDir::for_current_test("curves"));
    dir_ = tmp_->path();
  }

  fs::path write_text(const std::string& name, const std::string& text) const {
    const fs::path p = dir_ / name;
    std::ofstream(p, std::ios::binary) << text;
    return p;
  }
  static std::string read_text(const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  }
  size_t entry_count() const { return static_cast<size_t>(std::distance(fs::directory_iterator(dir_), {})); }

  std::optional<handsplat::test::TempDir> tmp_;  // removed with the fixture
  fs::path dir_;
};

// Two threads, three stage-1 series; the joint stage logs afterwards, as in the trainer.
CurveLog concurrent_log(int iterations) {
  CurveLog log;
  std::thread right([&] {
    for (int i = 0; i < iterations; ++i) log.add(make_row("single/right", i));
  });
  std::thread left_and_object([&] {
    for (int i = 0; i < iterations; ++i) {
      log.add(make_row("single/left", i));
      log.add(make_row("single/object", i));
    }
  });
  right.join();
  left_and_object.join();
  for (int i = 0; i < iterations / 2; ++i) log.add(make_row("joint", i));
  return log;
}

TEST_F(CurvesTest, ConcurrentAddsKeepEverySeriesInOrder) {
  constexpr int kIterations = 400;
  const std::vector<CurveRow> rows = concurrent_log(kIterations).rows();
  ASSERT_EQ(rows.size(), 3u * kIterations + kIterations / 2);
  std::map<std::string, int> next;
  for (const CurveRow& row : rows) {
    ASSERT_EQ(row.iteration, next[row.series]++) << row.series;
    ASSERT_EQ(row, make_row(row.series, row.iteration));
  }
  EXPECT_EQ(next.size(), 4u);
}

TEST_F(CurvesTest, CsvRoundTripIsExact) {
  const CurveLog log = concurrent_log(300);
  const fs::path p = dir_ / "curves.csv";
  log.write_csv(p);
  EXPECT_EQ(entry_count(), 1u);  // no temporary left beside it
  EXPECT_EQ(CurveLog::read_csv(p).rows(), log.rows());
}

TEST_F(CurvesTest, CsvIsLongFormatWithHeader) {
  CurveLog log;
  log.add({"joint", 7, 1.5, {{"total", 0.25}, {"ssim", 0.1}}});
  log.add({"single/left", 0, 0.0, {{"mask", 3.0}}});
  const fs::path p = dir_ / "curves.csv";
  log.write_csv(p);
  EXPECT_EQ(read_text(p),
            "series,iteration,seconds,term,value\n"
            "joint,7,1.5,total,0.25\n"
            "joint,7,1.5,ssim,0.1\n"
            "single/left,0,0,mask,3\n");
}

TEST_F(CurvesTest, SpecialValuesRoundTrip) {
  constexpr double kInf = std::numeric_limits<double>::infinity();
  CurveLog log;
  log.add({"joint", -1, 1e-300, {{"a", kInf}, {"b", -kInf}, {"c", std::nan("")}, {"d", -0.0}, {"e", 5e-324}}});
  const fs::path p = dir_ / "special.csv";
  log.write_csv(p);
  const std::vector<CurveRow> back = CurveLog::read_csv(p).rows();
  ASSERT_EQ(back.size(), 1u);
  EXPECT_EQ(back[0].iteration, -1);
  EXPECT_EQ(back[0].seconds, 1e-300);
  ASSERT_EQ(back[0].terms.size(), 5u);
  EXPECT_EQ(back[0].terms[0].second, kInf);
  EXPECT_EQ(back[0].terms[1].second, -kInf);
  EXPECT_TRUE(std::isnan(back[0].terms[2].second));
  EXPECT_TRUE(std::signbit(back[0].terms[3].second));
  EXPECT_EQ(back[0].terms[4].second, 5e-324);
}

TEST_F(CurvesTest, ReaderSplitsRowsOnKeyChangeOrRepeatedTerm) {
  const fs::path p = write_text("rows.csv",
                                "series,iteration,seconds,term,value\r\n"
                                "joint,1,2,total,1\r\n"
                                "\r\n"
                                "joint,1,2,ssim,2\r\n"
                                "joint,1,2,total,3\r\n"  // same key, repeated term: the same iteration logged twice
                                "joint,1,2.5,total,4\n"
                                "single/right,1,2.5,total,5\n");
  const std::vector<CurveRow> rows = CurveLog::read_csv(p).rows();
  ASSERT_EQ(rows.size(), 4u);
  EXPECT_EQ(rows[0], (CurveRow{"joint", 1, 2.0, {{"total", 1.0}, {"ssim", 2.0}}}));
  EXPECT_EQ(rows[1], (CurveRow{"joint", 1, 2.0, {{"total", 3.0}}}));
  EXPECT_EQ(rows[2], (CurveRow{"joint", 1, 2.5, {{"total", 4.0}}}));
  EXPECT_EQ(rows[3], (CurveRow{"single/right", 1, 2.5, {{"total", 5.0}}}));
}

TEST_F(CurvesTest, HeaderOnlyGivesAnEmptyLog) {
  const fs::path p = dir_ / "empty.csv";
  CurveLog().write_csv(p);
  EXPECT_TRUE(CurveLog::read_csv(p).rows().empty());
}

TEST_F(CurvesTest, MalformedLinesNameFileAndLine) {
  const std::string header = "series,iteration,seconds,term,value\n";
  const std::string good = "joint,0,0.5,total,1\n";
  struct Case {
    std::string text;
    int line;
    std::string says;
  };
  const std::vector<Case> cases = {
      {"series,iteration,time,term,value\n" + good, 1, "header"},
      {header + good + "joint,1,0.5,total\n", 3, "4 fields"},
      {header + "joint,1,0.5,total,1,2\n", 2, "6 fields"},
      {header + good + "joint,x,0.5,total,1\n", 3, "iteration 'x'"},
      {header + "joint,1.5,0.5,total,1\n", 2, "iteration '1.5'"},
      {header + "joint,99999999999,0.5,total,1\n", 2, "iteration"},
      {header + "joint,1,soon,total,1\n", 2, "seconds 'soon'"},
      {header + "joint,1,0.5,total,\n", 2, "value ''"},
      {header + "joint,1,0.5,total, 1\n", 2, "value ' 1'"},
      {header + "joint,1,0.5,total,1.0x\n", 2, "value '1.0x'"},
      {header + ",1,0.5,total,1\n", 2, "series name"},
      {header + good + good + "joint,1,0.5,,1\n", 4, "term name"},
  };
  for (size_t i = 0; i < cases.size(); ++i) {
    const fs::path p = write_text("bad" + std::to_string(i) + ".csv", cases[i].text);
    try {
      CurveLog::read_csv(p);
      ADD_FAILURE() << "case " << i << ": no error for\n" << cases[i].text;
    } catch (const std::runtime_error& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find(p.string() + ":" + std::to_string(cases[i].line) + ":"), std::string::npos)
          << "case " << i << ": " << what;
      EXPECT_NE(what.find(cases[i].says), std::string::npos) << "case " << i << ": " << what;
    }
  }
}

TEST_F(CurvesTest, MissingOrEmptyFileThrowsNamingIt) {
  const fs::path missing = dir_ / "missing.csv";
  EXPECT_THROW(
      {
        try {
          CurveLog::read_csv(missing);
        } catch (const std::runtime_error& e) {
          EXPECT_NE(std::string(e.what()).find(missing.string()), std::string::npos) << e.what();
          throw;
        }
      },
      std::runtime_error);
  EXPECT_THROW(CurveLog::read_csv(write_text("empty.csv", "")), std::runtime_error);
}

TEST_F(CurvesTest, AddRejectsNamesTheCsvCannotHold) {
  CurveLog log;
  EXPECT_THROW(log.add({"", 0, 0, {{"total", 1}}}), std::invalid_argument);
  EXPECT_THROW(log.add({"a,b", 0, 0, {{"total", 1}}}), std::invalid_argument);
  EXPECT_THROW(log.add({"joint", 0, 0, {{"to\ntal", 1}}}), std::invalid_argument);
  EXPECT_THROW(log.add({"joint", 0, 0, {{"", 1}}}), std::invalid_argument);
  EXPECT_TRUE(log.rows().empty());
}

TEST_F(CurvesTest, ClearAndCopy) {
  CurveLog log = concurrent_log(10);
  const CurveLog copy = log;
  log.clear();
  EXPECT_TRUE(log.rows().empty());
  EXPECT_EQ(copy.rows().size(), 35u);
  log = copy;
  EXPECT_EQ(log.rows(), copy.rows());
}

// Pixels whose channels differ clearly: curve colours, never the black, grey or white of text and axes.
int coloured_pixels(const cv::Mat& bgr) {
  int n = 0;
  for (int y = 0; y < bgr.rows; ++y) {
    for (int x = 0; x < bgr.cols; ++x) {
      const cv::Vec3b p = bgr.at<cv::Vec3b>(y, x);
      const int spread = std::max({p[0], p[1], p[2]}) - std::min({p[0], p[1], p[2]});
      n += spread > 60;
    }
  }
  return n;
}

int non_white_pixels(const cv::Mat& bgr) {
  int n = 0;
  for (int y = 0; y < bgr.rows; ++y) {
    for (int x = 0; x < bgr.cols; ++x) n += bgr.at<cv::Vec3b>(y, x) != cv::Vec3b(255, 255, 255);
  }
  return n;
}

TEST_F(CurvesTest, PlotHasTheStatedSizeAndDrawsCurves) {
  CurveLog log = concurrent_log(500);
  log.add({"single/object", 500, 9.0, {{"total", -1.0}, {"ssim", 0.0}}});  // non-positive: skipped, no crash
  const fs::path p = dir_ / "curves.png";
  log.write_plot_png(p);
  EXPECT_EQ(entry_count(), 1u);
  const cv::Mat img = cv::imread(p.string(), cv::IMREAD_UNCHANGED);
  ASSERT_FALSE(img.empty());
  EXPECT_EQ(img.cols, kCurvePlotWidth);
  EXPECT_EQ(img.rows, kCurvePlotHeight);
  EXPECT_EQ(img.type(), CV_8UC3);
  EXPECT_EQ(img.at<cv::Vec3b>(0, 0), cv::Vec3b(255, 255, 255));  // white background
  // Four panels of four curves over hundreds of pixels each: far more than a stray legend swatch.
  EXPECT_GT(coloured_pixels(img), 4000);
  EXPECT_GT(non_white_pixels(img), 20000);
}

TEST_F(CurvesTest, PlotCopesWithOnePointAndNoPositiveValues) {
  CurveLog log;
  log.add({"single/right", 3, 1.0, {{"total", 0.5}}});
  log.add({"single/left", 3, 1.0, {{"total", 0.0}}});
  log.add({"joint", 0, 1.0, {{"total", 2.0}}});
  log.add({"joint", 1, 2.0, {{"total", 2.0}}});  // flat: zero span on the log axis
  const fs::path p = dir_ / "few.png";
  log.write_plot_png(p);
  const cv::Mat img = cv::imread(p.string());
  ASSERT_FALSE(img.empty());
  EXPECT_EQ(img.size(), cv::Size(kCurvePlotWidth, kCurvePlotHeight));
  EXPECT_GT(coloured_pixels(img), 50);
}

TEST_F(CurvesTest, EmptyLogPlotsNoData) {
  const fs::path p = dir_ / "empty.png";
  CurveLog().write_plot_png(p);
  const cv::Mat img = cv::imread(p.string());
  ASSERT_FALSE(img.empty());
  EXPECT_EQ(img.size(), cv::Size(kCurvePlotWidth, kCurvePlotHeight));
  EXPECT_GT(non_white_pixels(img), 500);  // the "no data" text
  EXPECT_EQ(coloured_pixels(img), 0);     // and no curves
}

}  // namespace
}  // namespace handsplat::train
