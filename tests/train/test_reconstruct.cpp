// The two-stage trainer end to end on a small cut of the bundled sample (6 frames at 128², 512
// Gaussians per agent, deterministic gradient sums): parallel jobs give the same bits as sequential
// ones, an interrupted and resumed run the same bits as an uninterrupted one, stage 1 raises the PSNR
// inside the masks, and bad input or a mismatched resume fails before training with a named field.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <atomic>
#include <fstream>

#include "handsplat/io/tensor_archive.hpp"
#include "handsplat/models/hand_model.hpp"
#include "handsplat/train/curves.hpp"
#include "handsplat/train/reconstruct.hpp"
#include "handsplat/train/run_state.hpp"
#include "support/source_dir.hpp"
#include "support/synthetic.hpp"
#include "support/temp_dir.hpp"

namespace handsplat::test {
namespace {

namespace fs = std::filesystem;

train::TrainConfig tiny_config() {
  auto c = tiny_train_config(512);
  c.frame_count = 6;
  c.downscale = 2;
  c.single.iterations = 12;
  c.joint.iterations = 10;
  c.joint.batch_frames = 2;
  c.log_every = 2;
  c.checkpoint_every = 5;
  return c;
}

train::ReconstructOptions options(const fs::path& out, const train::TrainConfig& c) {
  return quiet_run_options(source_dir() / "data" / "sample", out, c);
}

// Every tensor of every final checkpoint, bit for bit.
void expect_same_checkpoints(const fs::path& a, const fs::path& b) {
  for (const char* name : {"single_right.bin", "single_left.bin", "single_object.bin", "joint.bin"}) {
    const auto x = io::read_tensor_archive(a / "checkpoints" / name);
    const auto y = io::read_tensor_archive(b / "checkpoints" / name);
    ASSERT_EQ(x.names(), y.names()) << name;
    for (const auto& n : x.names()) {
      if (x.has(n) && y.has(n)) {
        try {
          EXPECT_EQ(x.floats(n), y.floats(n)) << name << " " << n;
          continue;
        } catch (const std::runtime_error&) {
        }
        try {
          EXPECT_EQ(x.doubles(n), y.doubles(n)) << name << " " << n;
          continue;
        } catch (const std::runtime_error&) {
        }
        EXPECT_EQ(x.ints(n), y.ints(n)) << name << " " << n;
      }
    }
    EXPECT_EQ(x.meta().value("iteration", -1), y.meta().value("iteration", -2)) << name;
    EXPECT_TRUE(x.meta().value("done", false)) << name;
  }
}

class Reconstruct : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new TempDir("reconstruct");
    summary_ = new nlohmann::json(train::reconstruct(options(dir_->path() / "reference", tiny_config())));
  }
  static void TearDownTestSuite() {
    delete summary_;
    delete dir_;
  }
  static TempDir* dir_;
  static nlohmann::json* summary_;
};
TempDir* Reconstruct::dir_ = nullptr;
nlohmann::json* Reconstruct::summary_ = nullptr;

TEST_F(Reconstruct, WritesSummaryPredictionAndCurves) {
  const fs::path ref = dir_->path() / "reference";
  for (const char* f : {"summary.json", "config.json", "prediction.json", "object.ply", "curves.csv", "curves.png",
                        "train.log", "gaussians/right.ply", "gaussians/left.ply", "gaussians/object.ply",
                        "stages/initial/prediction.json", "stages/single/prediction.json"})
    EXPECT_TRUE(fs::exists(ref / f)) << f;
  const auto& s = *summary_;
  for (const char* stage : {"initial", "single", "joint"}) {
    ASSERT_TRUE(s["metrics"].contains(stage)) << stage;
    EXPECT_TRUE(s["metrics"][stage]["cd_h"].is_number()) << stage;
  }
  // The initial estimate's scores involve no training: HOLD's metrics of the bundled sample's first 6
  // frames, double-precision host code, measured CD_h 46.66 cm² and MPJPE 21.44 mm; to 1 %.
  EXPECT_NEAR(s["metrics"]["initial"]["cd_h"].get<double>(), 46.66, 0.47);
  EXPECT_NEAR(s["metrics"]["initial"]["mpjpe"].get<double>(), 21.44, 0.21);
  EXPECT_EQ(s["stages"]["single"]["right"]["iterations_run"], 12);
  EXPECT_EQ(s["stages"]["joint"]["iterations_run"], 10);
  EXPECT_FALSE(s["kernels"].empty());
  // PSNR inside the masks (psnr_masked_db), the same to 1e-5 dB on PoCL and on rusticl: initial 11.93,
  // single 12.06, joint 12.10. The initial value renders the untrained agents at the initial poses, so it
  // depends on initialisation and rendering alone: to 0.05 dB. Stage 1's 12 iterations raise it by 0.13 dB
  // (at least 0.05 dB here) and stage 2 keeps it (no more than 0.05 dB lower).
  const auto psnr = [&](const char* stage) { return s["psnr_masked_db"][stage].get<double>(); };
  EXPECT_NEAR(psnr("initial"), 11.93, 0.05);
  EXPECT_GT(psnr("single"), psnr("initial") + 0.05);
  EXPECT_GT(psnr("joint"), psnr("single") - 0.05);
  // Per agent inside its own mask, and the side-by-side pictures of 4 evenly spaced frames (0, 2, 3, 5).
  // No agent renders worse after training than untrained (measured: every stage at or above the initial
  // value, the object by 0.004 dB, the right hand by 1.1 dB after stage 2); 0.01 dB of slack.
  for (const char* stage : {"initial", "single", "joint"}) {
    for (const char* agent : {"right", "left", "object"}) {
      ASSERT_TRUE(s["psnr_agent_db"][stage][agent].is_number()) << stage << " " << agent;
      EXPECT_GT(s["psnr_agent_db"][stage][agent].get<double>(),
                s["psnr_agent_db"]["initial"][agent].get<double>() - 0.01)
          << stage << " " << agent;
    }
    EXPECT_TRUE(fs::exists(ref / "diagnostics" / (std::string(stage) + ".png"))) << stage;
    for (int f : {0, 2, 3, 5})
      EXPECT_TRUE(fs::exists(ref / "diagnostics" / stage / fmt::format("{:06d}.png", f))) << stage << " " << f;
  }
  // The joint stage pulls the hands towards the object: its contact term falls. (PSNR and CD_h gains
  // need more iterations than this test runs: tests/train/test_fast_profile.cpp checks them.)
  const auto curves = train::CurveLog::read_csv(ref / "curves.csv").rows();
  std::vector<double> contact;
  for (const auto& row : curves)
    if (row.series == "joint")
      for (const auto& [name, value] : row.terms)
        if (name == "contact") contact.push_back(value);
  ASSERT_GE(contact.size(), 2u);
  EXPECT_LT(contact.back(), contact.front());
}

TEST_F(Reconstruct, SequentialJobsGiveTheSameBitsAsParallelOnes) {
  auto c = tiny_config();
  c.parallel = false;
  train::reconstruct(options(dir_->path() / "sequential", c));
  expect_same_checkpoints(dir_->path() / "reference", dir_->path() / "sequential");
}

TEST_F(Reconstruct, JobsOnSubDevicesGiveTheSameBits) {
  auto c = tiny_config();
  c.fission = true;  // where the device cannot be split, the jobs share it and this still holds
  const auto s = train::reconstruct(options(dir_->path() / "fission", c));
  expect_same_checkpoints(dir_->path() / "reference", dir_->path() / "fission");
  EXPECT_TRUE(s["stages"]["single"]["right"]["device"].is_string());
}

TEST_F(Reconstruct, ResumedRunGivesTheSameBitsAsAnUninterruptedOne) {
  const fs::path out = dir_->path() / "resumed";
  auto o = options(out, tiny_config());
  o.stop_after = 7;  // stage 1 stops at 7 of 12
  EXPECT_THROW(train::reconstruct(o), train::Interrupted);
  EXPECT_TRUE(fs::exists(out / "checkpoints" / "single_right.bin"));
  EXPECT_FALSE(fs::exists(out / "summary.json"));
  o.resume = true;  // stage 1 finishes (5 more), the joint stage stops at 7 of 10
  EXPECT_THROW(train::reconstruct(o), train::Interrupted);
  EXPECT_TRUE(fs::exists(out / "checkpoints" / "joint.bin"));
  o.stop_after = -1;
  const auto s = train::reconstruct(o);
  EXPECT_EQ(s["stages"]["joint"]["iterations_run"], 3);
  expect_same_checkpoints(dir_->path() / "reference", out);
  EXPECT_EQ(s["metrics"]["joint"]["cd_h"], (*summary_)["metrics"]["joint"]["cd_h"]);
}

// The joint stage with the contact in depth (its proximal steps) and the shared Γ offset (its own Adam
// moments, checkpointed): a run stopped in each stage and resumed gives the bits of an uninterrupted one.
TEST_F(Reconstruct, ContactInDepthAndSharedOffsetResumeToTheSameBits) {
  auto c = tiny_config();
  c.joint.ray_contact_weight = 20;
  c.joint.lr_transl_shared = 1e-3;
  const fs::path ref = dir_->path() / "in_depth", out = dir_->path() / "in_depth-resumed";
  const auto s = train::reconstruct(options(ref, c));
  auto o = options(out, c);
  o.stop_after = 7;
  EXPECT_THROW(train::reconstruct(o), train::Interrupted);
  o.resume = true;  // stage 1 finishes, the joint stage stops at 7 of 10
  EXPECT_THROW(train::reconstruct(o), train::Interrupted);
  o.stop_after = -1;
  const auto r = train::reconstruct(o);
  expect_same_checkpoints(ref, out);
  EXPECT_EQ(r["metrics"]["joint"]["cd_h"], s["metrics"]["joint"]["cd_h"]);
  // The terms ran: the joint stage's curve logs the contact in depth.
  bool logged = false;
  for (const auto& row : train::CurveLog::read_csv(ref / "curves.csv").rows())
    for (const auto& [name, value] : row.terms) logged |= row.series == "joint" && name == "ray_contact";
  EXPECT_TRUE(logged);
}

// The object densified (passes after iterations 2, 5 and 8; a low threshold so every pass adds rows):
// its count changes between checkpoints, and a run stopped mid-interval and resumed gives the bits of
// an uninterrupted one, in parallel or in sequence.
train::TrainConfig densified_config() {
  auto c = tiny_config();
  c.agents.object_explicit = true;
  c.single.densify.every = 3;
  c.single.densify.from = 0;
  c.single.densify.until = 10;
  c.single.densify.grad_threshold = 1e-7;
  c.single.densify.max_gaussians = 700;
  return c;
}

TEST_F(Reconstruct, DensifiedObjectResumesToTheSameBits) {
  const fs::path ref = dir_->path() / "densified", out = dir_->path() / "densified-resumed";
  const auto s = train::reconstruct(options(ref, densified_config()));
  const int count = s["gaussians"]["object"].get<int>();
  EXPECT_GT(count, 512);
  EXPECT_LE(count, 700);
  EXPECT_EQ(s["gaussians"]["right"].get<int>(), 512);  // hands are never densified
  auto o = options(out, densified_config());
  o.config.parallel = false;
  o.stop_after = 7;  // after the passes at 2 and 5, with statistics of 6 and 7 accumulated
  EXPECT_THROW(train::reconstruct(o), train::Interrupted);
  o.resume = true;
  o.stop_after = -1;
  const auto r = train::reconstruct(o);
  EXPECT_EQ(r["gaussians"]["object"].get<int>(), count);
  expect_same_checkpoints(ref, out);
  EXPECT_EQ(r["metrics"]["joint"]["cd"], s["metrics"]["joint"]["cd"]);
}

TEST_F(Reconstruct, ResumeRefusesAnotherConfiguration) {
  const fs::path out = dir_->path() / "other";
  auto o = options(out, tiny_config());
  o.stop_after = 3;
  EXPECT_THROW(train::reconstruct(o), train::Interrupted);
  o.resume = true;
  o.stop_after = -1;
  o.config.single.lr_frame *= 2;
  try {
    train::reconstruct(o);
    FAIL() << "expected an error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("/single/lr_frame"), std::string::npos) << e.what();
  }
}

TEST_F(Reconstruct, ResumeWithOnlyJointChangesReusesStageOne) {
  const fs::path out = dir_->path() / "joint-only";
  fs::copy(dir_->path() / "reference", out, fs::copy_options::recursive);
  auto o = options(out, tiny_config());
  o.resume = true;
  o.config.joint.iterations = 4;
  const auto s = train::reconstruct(o);
  EXPECT_EQ(s["stages"]["single"]["right"]["iterations_run"], 0);
  EXPECT_EQ(s["stages"]["joint"]["iterations_run"], 4);  // restarted, not resumed from the old joint.bin
}

TEST_F(Reconstruct, ResumeRefusesOtherInputs) {
  const fs::path out = dir_->path() / "other-inputs";
  fs::copy(dir_->path() / "reference", out, fs::copy_options::recursive);
  auto o = options(out, tiny_config());
  o.resume = true;
  o.config.first_frame = 1;  // a frame selection is part of the configuration...
  EXPECT_THROW(train::reconstruct(o), std::runtime_error);
  o.config = tiny_config();
  o.models_dir = out / "elsewhere";  // ...the hand models folder of run.json
  fs::create_directories(o.models_dir);
  fs::copy(source_dir() / "data" / "models", o.models_dir, fs::copy_options::recursive);
  try {
    train::reconstruct(o);
    FAIL() << "expected an error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("run.json: the earlier run had other inputs (first difference at '/models')"),
              std::string::npos)
        << e.what();
  }
}

TEST_F(Reconstruct, JointStageCanMoveTheGlobalOrientationToo) {
  auto c = tiny_config();
  c.joint.learn_global_orient = true;  // the released code's option: Φ through the full decoder backward
  train::reconstruct(options(dir_->path() / "orient", c));
  for (const char* hand : {"right", "left"}) {
    const auto single =
        io::read_tensor_archive(dir_->path() / "orient" / "checkpoints" / fmt::format("single_{}.bin", hand));
    const auto joint = io::read_tensor_archive(dir_->path() / "orient" / "checkpoints" / "joint.bin");
    const auto& a = single.doubles(std::string(hand) + "/track");
    const auto& b = joint.doubles(std::string(hand) + "/track");
    ASSERT_EQ(a.size(), b.size());
    double moved_phi = 0, moved_other = 0;
    for (size_t i = 0; i < a.size(); ++i) {
      const int col = static_cast<int>(i % models::kNumParams);
      const double d = std::abs(a[i] - b[i]);
      if (col < 3)
        moved_phi += d;
      else if (col < models::kGammaOffset)
        moved_other += d;
    }
    EXPECT_GT(moved_phi, 0.0) << hand;
    EXPECT_EQ(moved_other, 0.0) << hand << ": θ and β stay as stage 1 left them";
  }
}

TEST_F(Reconstruct, HandCentresRateZeroKeepsTheHandsCentresOnTheMesh) {
  auto held = tiny_config();
  held.single.hand_centres_rate = 0;
  held.joint.iterations = 0;
  auto untrained = held;
  untrained.single.iterations = 0;
  train::reconstruct(options(dir_->path() / "held", held));
  train::reconstruct(options(dir_->path() / "untrained", untrained));
  auto means = [&](const char* run, const char* agent) {
    return io::read_tensor_archive(dir_->path() / run / "checkpoints" / fmt::format("single_{}.bin", agent))
        .floats(std::string(agent) + "/means");
  };
  for (const char* hand : {"right", "left"}) {
    EXPECT_EQ(means("held", hand), means("untrained", hand)) << hand;
    EXPECT_NE(means("reference", hand), means("untrained", hand)) << hand << ": at rate 1 the centres move";
  }
  EXPECT_NE(means("held", "object"), means("untrained", "object")) << "the object's centres keep their rate";
}

TEST(ReconstructInput, StopRequestSavesCheckpointsAndThrows) {
  TempDir d("stop");
  std::atomic<bool> stop{true};  // as if Ctrl-C came before the first iteration
  auto o = options(d.path() / "out", tiny_config());
  o.stop = &stop;
  EXPECT_THROW(train::reconstruct(o), train::Interrupted);
  for (const char* agent : {"right", "left", "object"}) {
    const auto a = io::read_tensor_archive(d.path() / "out" / "checkpoints" / fmt::format("single_{}.bin", agent));
    EXPECT_EQ(a.meta().value("iteration", -1), 0) << agent;
    EXPECT_FALSE(a.meta().value("done", true)) << agent;
  }
}

TEST(ReconstructInput, NothingToResumeIsAnError) {
  TempDir d("resume-nothing");
  auto o = options(d.path() / "out", tiny_config());
  o.resume = true;
  try {
    train::reconstruct(o);
    FAIL() << "expected an error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("nothing to resume"), std::string::npos) << e.what();
  }
}

TEST(ReconstructInput, BadSequenceFailsBeforeTrainingWithEveryProblem) {
  TempDir d("bad-sequence");
  const fs::path seq = d.path() / "seq";
  fs::copy(source_dir() / "data" / "sample", seq, fs::copy_options::recursive);
  fs::remove(seq / "images" / "000003.jpg");
  fs::remove(seq / "masks" / "left" / "000004.png");
  auto o = options(d.path() / "out", tiny_config());
  o.sequence_dir = seq;
  try {
    train::reconstruct(o);
    FAIL() << "expected an error";
  } catch (const std::runtime_error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("000003.jpg"), std::string::npos) << what;
    EXPECT_NE(what.find("000004.png"), std::string::npos) << what;
  }
  EXPECT_FALSE(fs::exists(d.path() / "out" / "checkpoints" / "single_right.bin"));
}

}  // namespace
}  // namespace handsplat::test
