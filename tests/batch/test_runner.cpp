// `handsplat batch` and `handsplat report` on three tiny synthetic sequences (4 frames at 64², 256
// Gaussians per agent, a few iterations): one broken (reported, the others go on), one scored against a
// ground truth kept in another folder, and one interrupted and then resumed, after which only it ran
// again. Then the report's tables and means over the set, with a missing sequence.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <atomic>
#include <fstream>

#include "handsplat/batch/report.hpp"
#include "handsplat/batch/runner.hpp"
#include "handsplat/eval/prediction.hpp"
#include "support/source_dir.hpp"
#include "support/synthetic.hpp"
#include "support/temp_dir.hpp"

namespace handsplat::test {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

json read_json(const fs::path& file) {
  std::ifstream in(file);
  return json::parse(in);
}

std::string read_text(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), {}};
}

train::TrainConfig tiny_config() {
  auto c = tiny_train_config(256);
  c.single.iterations = 6;
  c.joint.iterations = 4;
  c.joint.batch_frames = 2;
  c.log_every = 2;
  c.checkpoint_every = 2;
  c.output.video = c.output.renders = c.output.exr = c.output.meshes = false;
  c.output.diagnostic_frames = 0;
  return c;
}

models::synth::SynthOptions tiny_sequence(unsigned long long seed, const std::string& object) {
  models::synth::SynthOptions so;
  so.frames = 4;
  so.width = so.height = 64;
  so.seed = seed;
  so.object = object;
  so.supersample = 1;
  return so;
}

// a: a box with its own truth. broken: its sequence.json cut short. c: a bottle whose truth lies in
// another folder (c_truth), trained 8 stage-1 iterations instead of 6 by its override. d (optional):
// listed, never run.
json manifest_json(const fs::path& dir, bool with_d) {
  json seqs = {{{"name", "a"}, {"path", (dir / "a").string()}},
               {{"name", "broken"}, {"path", (dir / "broken").string()}},
               {{"name", "c"},
                {"path", (dir / "c").string()},
                {"ground_truth", (dir / "c_truth").string()},
                {"config", {{"single", {{"iterations", 8}}}}}}};
  if (with_d) seqs.push_back({{"name", "d"}, {"path", (dir / "d").string()}});
  return {{"config", train::to_json(tiny_config())}, {"sequences", seqs}};
}

class Batch : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new TempDir("batch-runner");
    const fs::path d = dir_->path();
    write_synthetic_sequence(d / "a", tiny_sequence(1, "box"));
    write_synthetic_sequence(d / "broken", tiny_sequence(3, "box"));
    std::ofstream(d / "broken" / "sequence.json", std::ios::trunc) << "{\"format\": \"handsplat-sequence\",";
    write_synthetic_sequence(d / "c_truth", tiny_sequence(2, "bottle"));
    fs::copy(d / "c_truth", d / "c", fs::copy_options::recursive);
    json seq = read_json(d / "c" / "sequence.json");
    seq.erase("ground_truth");  // c itself has no truth: the manifest's c_truth scores it
    std::ofstream(d / "c" / "sequence.json", std::ios::trunc) << seq.dump(2);
  }
  static void TearDownTestSuite() { delete dir_; }

  static batch::BatchOptions options() {
    batch::BatchOptions o;
    o.root = dir_->path() / "out";
    o.models_dir = source_dir() / "data" / "models";
    o.quiet = true;
    o.write_outputs = false;
    return o;
  }
  static batch::Manifest manifest(bool with_d = false) {
    return batch::parse_manifest(manifest_json(dir_->path(), with_d), dir_->path() / "m.json", dir_->path());
  }
  static batch::SequenceStatus status(const std::string& name) {
    auto s = batch::read_status(dir_->path() / "out" / name);
    EXPECT_TRUE(s.has_value()) << name;
    return s.value_or(batch::SequenceStatus{});
  }
  static TempDir* dir_;
};
TempDir* Batch::dir_ = nullptr;

std::vector<std::string> results(const batch::BatchResult& r) {
  std::vector<std::string> v;
  for (const auto& o : r.outcomes) v.push_back(o.name + ":" + o.result);
  return v;
}

// One test: each step builds on the previous one's output root.
TEST_F(Batch, RunsSkipsRecordsFailuresResumesAndReports) {
  const fs::path out = dir_->path() / "out";
  using V = std::vector<std::string>;

  // 1. One entry, as a job array's task 0 runs it: only a.
  auto o = options();
  o.index = 0;
  auto r = batch::run_batch(manifest(), o);
  EXPECT_EQ(results(r), (V{"a:done"}));
  EXPECT_EQ(r.exit_code(), 0);
  EXPECT_EQ(status("a").state, batch::State::kDone);
  EXPECT_FALSE(fs::exists(out / "c"));
  const std::string a_summary = read_text(out / "a" / "summary.json");
  o.index = 7;
  EXPECT_THROW(batch::run_batch(manifest(), o), std::runtime_error);

  // 2. Everything, interrupted 3 iterations into each training job: a is skipped, broken fails with
  // the file named and does not stop c, which is interrupted with its checkpoints saved.
  o = options();
  o.stop_after = 3;
  r = batch::run_batch(manifest(), o);
  EXPECT_EQ(results(r), (V{"a:skipped", "broken:failed", "c:interrupted"}));
  EXPECT_EQ(r.exit_code(), 130);
  const auto broken = status("broken");
  EXPECT_EQ(broken.state, batch::State::kFailed);
  EXPECT_NE(broken.error.find((dir_->path() / "broken" / "sequence.json").string()), std::string::npos) << broken.error;
  EXPECT_EQ(status("c").state, batch::State::kInterrupted);
  EXPECT_TRUE(fs::exists(out / "c" / "checkpoints" / "single_right.bin"));
  EXPECT_FALSE(fs::exists(out / "c" / "summary.json"));
  {
    const auto report = batch::build_report(out);
    EXPECT_EQ(report.count("done"), 1);
    EXPECT_EQ(report.count("interrupted"), 1);
    EXPECT_EQ(report.means.at("joint").at("cd_h").count, 1);  // a alone
  }

  // 3. Again, uninterrupted: only c trains, from iteration 3 of its 8; broken is retried and fails again.
  r = batch::run_batch(manifest(), options());
  EXPECT_EQ(results(r), (V{"a:skipped", "broken:failed", "c:done"}));
  EXPECT_EQ(r.exit_code(), 1);
  EXPECT_EQ(r.outcomes[2].message, "resumed");
  EXPECT_EQ(read_text(out / "a" / "summary.json"), a_summary);  // a did not run again
  EXPECT_EQ(status("a").attempts, 1);
  EXPECT_EQ(status("broken").attempts, 2);
  const auto c = status("c");
  EXPECT_EQ(c.attempts, 2);
  const json c_summary = read_json(out / "c" / "summary.json");
  for (const char* agent : {"right", "left", "object"}) {
    EXPECT_EQ(c_summary["stages"]["single"][agent]["iterations"], 8) << agent;
    EXPECT_EQ(c_summary["stages"]["single"][agent]["iterations_run"], 5) << agent;
  }
  // c is scored against c_truth after every stage; the initial stage's score is that of c_truth's own
  // initial estimate (the same geometry, by another path through the evaluation).
  for (const char* stage : {"initial", "single", "joint"}) ASSERT_TRUE(c.metrics[stage]["cd_h"].is_number()) << stage;
  EXPECT_TRUE(fs::exists(out / "c" / "stages" / "single" / "evaluation.json"));
  const auto initial = eval::evaluate_initial_estimate(dir_->path() / "c_truth", source_dir() / "data" / "models");
  EXPECT_NEAR(c.metrics["initial"]["cd_h"].get<double>(), *initial.cd_h, 1e-6 * *initial.cd_h);
  EXPECT_NEAR(c.metrics["initial"]["mpjpe"].get<double>(), *initial.mpjpe, 1e-6 * *initial.mpjpe);
  // a's metrics are the ones its own run wrote.
  EXPECT_EQ(status("a").metrics, read_json(out / "a" / "summary.json")["metrics"]);

  // 3b. The manifest now gives a another configuration: a is still skipped, and the skip says so.
  json changed = manifest_json(dir_->path(), false);
  changed["sequences"][0]["config"] = {{"single", {{"iterations", 9}}}};
  o = options();
  o.index = 0;
  r = batch::run_batch(batch::parse_manifest(changed, dir_->path() / "m.json", dir_->path()), o);
  EXPECT_EQ(results(r), (V{"a:skipped"}));
  EXPECT_NE(r.outcomes[0].message.find("first difference at '/single/iterations'"), std::string::npos)
      << r.outcomes[0].message;

  // 4. A stop request before anything runs: nothing runs, and batch.json now lists d too.
  std::atomic<bool> stop{true};
  o = options();
  o.stop = &stop;
  r = batch::run_batch(manifest(true), o);
  EXPECT_EQ(results(r), (V{"a:not run", "broken:not run", "c:not run", "d:not run"}));
  EXPECT_EQ(r.exit_code(), 130);

  // 5. The report: a and c done, broken failed with its error, d missing; means over a and c.
  const auto report = batch::build_report(out);
  ASSERT_EQ(report.sequences.size(), 4u);
  V states;
  for (const auto& s : report.sequences) states.push_back(s.name + ":" + s.state);
  EXPECT_EQ(states, (V{"a:done", "broken:failed", "c:done", "d:missing"}));
  const json a_metrics = status("a").metrics;
  for (const auto& stage : batch::kReportStages)
    for (const auto& metric : batch::kReportMetrics) {
      const auto& m = report.means.at(stage).at(metric);
      ASSERT_EQ(m.count, 2) << stage << " " << metric;
      EXPECT_DOUBLE_EQ(*m.mean, (a_metrics[stage][metric].get<double>() + c.metrics[stage][metric].get<double>()) / 2)
          << stage << " " << metric;
    }
  EXPECT_NEAR(*report.wall_seconds.mean, (status("a").wall_seconds + c.wall_seconds) / 2, 1e-9);
  EXPECT_GT(c.wall_seconds, 0.0);

  const json j = batch::to_json(report);
  EXPECT_EQ(j["by_state"]["failed"], json::array({"broken"}));
  EXPECT_EQ(j["by_state"]["missing"], json::array({"d"}));
  EXPECT_EQ(j["sequences"][1]["metrics"], json());  // a failed sequence has no scores
  EXPECT_EQ(j["means"]["joint"]["cd_h"]["count"], 2);
  const std::string md = batch::format_markdown(report);
  for (const std::string want :
       {"4 sequences: 2 done, 1 failed, 1 missing", "## After stage 2 (joint): the result", "## Initial estimate",
        "| **mean** (2) |", "| broken | failed | 2 |", "| d | missing | 0 | – |"})
    EXPECT_NE(md.find(want), std::string::npos) << "want '" << want << "' in:\n" << md;
  EXPECT_NE(md.find(fmt::format("| a | {:.2f} |", a_metrics["joint"]["cd_h"].get<double>())), std::string::npos) << md;
}

TEST_F(Batch, ReportRefusesAFolderThatIsNoBatchOutput) {
  TempDir empty("batch-empty");
  EXPECT_THROW(batch::build_report(empty.path()), std::runtime_error);
}

}  // namespace
}  // namespace handsplat::test
