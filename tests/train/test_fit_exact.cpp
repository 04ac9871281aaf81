// Stage 1 on a flat-shaded synthetic sequence with exact initial parameters: a perfect fit
// by view-independent colours exists there, so training must learn the appearance without moving the
// parameters off the truth. Short: 8 frames at 128², the fast profile's loss and schedule choices
// with fewer iterations and Gaussians. Checks the hands' root-relative joint error and CD_h against
// the initial estimate's, and that the fit raised the PSNR inside every agent's mask.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include "handsplat/train/config.hpp"
#include "handsplat/train/reconstruct.hpp"
#include "support/synthetic.hpp"
#include "support/temp_dir.hpp"

namespace handsplat::test {
namespace {

// Bounds of the fast profile's targets (docs/training.md: MPJPE <= 1 mm, CD_h within 0.3 cm² of the
// initial estimate), which this shorter run must meet as well.
constexpr double kMaxMpjpeMm = 1.0;
constexpr double kMaxCdhRiseCm2 = 0.3;

TEST(FitExact, FlatShadedExactParametersStayExact) {
  TempDir dir("fit_exact");
  const auto so = exact_box_options(8, models::synth::ShadingModel::kFlat);
  write_synthetic_sequence(dir.path() / "seq", so);

  auto c = short_fit_config();
  train::ReconstructOptions o;
  o.sequence_dir = dir.path() / "seq";
  o.models_dir = source_dir() / "data" / "models";
  o.out_dir = dir.path() / "out";
  o.config = c;
  o.quiet = true;
  o.write_outputs = false;
  const auto summary = train::reconstruct(o);
  const auto& m = summary.at("metrics");
  const double mpjpe = m.at("single").at("mpjpe").get<double>();
  const double cdh0 = m.at("initial").at("cd_h").get<double>(), cdh1 = m.at("single").at("cd_h").get<double>();
  std::printf("MPJPE %.3f mm, CD_h %.3f -> %.3f cm²\n", mpjpe, cdh0, cdh1);
  EXPECT_LE(mpjpe, kMaxMpjpeMm);
  EXPECT_LE(cdh1, cdh0 + kMaxCdhRiseCm2);
  for (const char* agent : {"right", "left", "object"}) {
    const double p0 = summary.at("psnr_agent_db").at("initial").at(agent).get<double>();
    const double p1 = summary.at("psnr_agent_db").at("single").at(agent).get<double>();
    std::printf("%s PSNR %.2f -> %.2f dB\n", agent, p0, p1);
    EXPECT_GT(p1, p0 + 3.0) << agent;  // untrained colours are grey: a fit gains far more than 3 dB
  }
}

}  // namespace
}  // namespace handsplat::test
