// Stage 1 with the object's explicit Gaussians and 3DGS densification (train/densify.hpp) on a
// flat-shaded synthetic sequence with exact parameters (as train.fit_exact): densification changes the
// object's count within the cap and does not lower the object's PSNR inside its mask against the same
// run without it. Short: 8 frames at 128², 150 iterations, 1024 Gaussians per agent.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include "handsplat/train/config.hpp"
#include "handsplat/train/reconstruct.hpp"
#include "support/synthetic.hpp"
#include "support/temp_dir.hpp"

namespace handsplat::test {
namespace {

// Measured with this test's settings: the densified object 0.0-0.5 dB above the fixed count's; the
// slack covers that without admitting a densification that blurs the object.
constexpr double kPsnrSlackDb = 0.1;
constexpr int kCap = 2048;

nlohmann::json run(const std::filesystem::path& seq, const std::filesystem::path& out, bool densify) {
  auto c = short_fit_config();
  c.agents.object_explicit = true;
  if (densify) {
    c.single.densify.every = 25;
    c.single.densify.from = 25;
    c.single.densify.until = 100;
    c.single.densify.max_gaussians = kCap;
  }
  return train::reconstruct(quiet_run_options(seq, out, c));
}

TEST(FitDensify, DensifiedObjectStaysWithinTheCapAndDoesNotRenderWorse) {
  TempDir dir("fit_densify");
  write_synthetic_sequence(dir.path() / "seq", exact_box_options(8, models::synth::ShadingModel::kFlat));
  const auto fixed = run(dir.path() / "seq", dir.path() / "fixed", false);
  const auto dense = run(dir.path() / "seq", dir.path() / "dense", true);
  const int n0 = fixed.at("gaussians").at("object").get<int>(), n1 = dense.at("gaussians").at("object").get<int>();
  const auto psnr = [](const nlohmann::json& s) {
    return s.at("psnr_agent_db").at("single").at("object").get<double>();
  };
  std::printf("object: %d Gaussians, %.2f dB; densified: %d Gaussians, %.2f dB\n", n0, psnr(fixed), n1, psnr(dense));
  EXPECT_EQ(n0, 1024);
  EXPECT_NE(n1, n0);
  EXPECT_LE(n1, kCap);
  EXPECT_GE(psnr(dense), psnr(fixed) - kPsnrSlackDb);
  for (const char* hand : {"right", "left"}) EXPECT_EQ(dense.at("gaussians").at(hand).get<int>(), 1024) << hand;
}

}  // namespace
}  // namespace handsplat::test
