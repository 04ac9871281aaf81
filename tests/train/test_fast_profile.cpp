// The README's main job: `fast` profile on the bundled sample (48 frames, 256²), every output.
// Stated bounds (measured 2026-12-18 on the 2-core PoCL machine: PSNR inside the masks 11.45 dB
// initial -> 17.95 after stage 1 -> 16.83 after stage 2; CD_h 47.7 -> 33.2 -> 3.35 cm²):
//   stage-1 losses fall (mean of the last five logged totals below the first five), the PSNR inside
//   the masks ends at least 4 dB above the initial one (measured +5.4; other devices round
//   differently, and a stage-1 change that costs more than a dB should fail here), and the joint stage
//   ends with CD_h at most a fifth of the initial estimate's (measured 7 %; before the joint stage
//   compared images as stage 1 does it ended at 17 %).
#include <gtest/gtest.h>

#include "handsplat/io/gaussian_ply.hpp"
#include "handsplat/train/curves.hpp"
#include "handsplat/train/reconstruct.hpp"
#include "support/source_dir.hpp"
#include "support/temp_dir.hpp"

namespace handsplat::test {
namespace {

namespace fs = std::filesystem;

TEST(FastProfile, BundledSampleEndToEnd) {
  TempDir dir("fast-profile");
  train::ReconstructOptions o;
  o.sequence_dir = source_dir() / "data" / "sample";
  o.models_dir = source_dir() / "data" / "models";
  o.out_dir = dir.path() / "out";
  o.config = train::profile_config("fast");
  o.quiet = true;
  const auto s = train::reconstruct(o);
  const fs::path out = o.out_dir;

  // Losses fall in every stage-1 job.
  const auto rows = train::CurveLog::read_csv(out / "curves.csv").rows();
  for (const char* series : {"single/right", "single/left", "single/object"}) {
    std::vector<double> totals;
    for (const auto& r : rows)
      if (r.series == series) totals.push_back(r.terms.front().second);
    ASSERT_GE(totals.size(), 10u) << series;
    double first = 0, last = 0;
    for (int i = 0; i < 5; ++i) {
      first += totals[i];
      last += totals[totals.size() - 1 - i];
    }
    EXPECT_LT(last, first) << series;
  }
  const double psnr0 = s["psnr_masked_db"]["initial"], psnr2 = s["psnr_masked_db"]["joint"];
  EXPECT_GT(psnr2, psnr0 + 4.0) << "PSNR inside the masks, initial " << psnr0 << " dB, final " << psnr2 << " dB";
  const double cd0 = s["metrics"]["initial"]["cd_h"], cd2 = s["metrics"]["joint"]["cd_h"];
  EXPECT_LT(cd2, 0.2 * cd0) << "CD_h initial " << cd0 << " cm², joint " << cd2 << " cm²";
  RecordProperty("psnr_initial", std::to_string(psnr0));
  RecordProperty("psnr_joint", std::to_string(psnr2));
  RecordProperty("cd_h_initial", std::to_string(cd0));
  RecordProperty("cd_h_joint", std::to_string(cd2));

  // Every output of docs/training.md, "Outputs (`OUT_DIR/`)".
  for (const char* agent : {"right", "left", "object"}) {
    const auto ply = io::read_gaussian_ply(out / "gaussians" / (std::string(agent) + ".ply"));
    const int want = std::string(agent) == "object" ? o.config.agents.object_gaussians : o.config.agents.hand_gaussians;
    EXPECT_EQ(ply.count, static_cast<size_t>(want)) << agent;
    EXPECT_GE(ply.index_of("f_dc_0"), 0);
  }
  const int T = s["frames"];
  EXPECT_EQ(T, 48);
  auto count = [](const fs::path& d, const std::string& ext) {
    int n = 0;
    for (const auto& e : fs::directory_iterator(d)) n += e.path().extension() == ext;
    return n;
  };
  EXPECT_EQ(count(out / "renders" / "input", ".png"), T);
  EXPECT_EQ(count(out / "renders" / "side", ".png"), T);
  EXPECT_EQ(count(out / "exr", ".exr"), T);
  EXPECT_EQ(count(out / "meshes", ".ply"), 3 * T);
  for (const char* f : {"renders/input.avi", "renders/side.avi", "params.json", "prediction.json", "object.ply",
                        "evaluation.json", "curves.csv", "curves.png", "summary.json", "train.log"})
    EXPECT_TRUE(fs::exists(out / f)) << f;
}

}  // namespace
}  // namespace handsplat::test
