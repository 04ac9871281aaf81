// The joint stage's image terms end to end (host/train/joint_stage.cpp through train/image_terms.hpp):
// a short flat-shaded synthetic sequence whose initial estimate is exact but for the right hand, shifted
// sideways in every frame (across the viewing ray, so the image sees it). Stage 1 learns appearance
// with the parameters and the Gaussians' centres held; the joint stage, with no contact term, then moves Γ by the image
// terms alone. Both ways of ImageComparison (the released one: random background, per-area terms, alpha silhouette; the
// paper's wording: black, means over the image) must bring the hand most of the way back across the viewing ray.
#include <gtest/gtest.h>

#include <cmath>

#include "handsplat/io/sequence.hpp"
#include "handsplat/io/tensor_archive.hpp"
#include "handsplat/train/config.hpp"
#include "handsplat/train/reconstruct.hpp"
#include "support/synthetic.hpp"
#include "support/temp_dir.hpp"

namespace handsplat::test {
namespace {

constexpr int kP = models::kNumParams;
constexpr double kShift = 0.012;  // m, along the camera's x axis

// Mean over frames of the right hand's Γ_t − Γ_t^true across the viewing direction (x, y of the
// camera), what the image sees; depth is the contact term's to fix.
double lateral_error(const std::vector<double>& track, const io::HandTrack& truth) {
  double sum = 0;
  for (int t = 0; t < truth.num_frames(); ++t) {
    const double* g = track.data() + t * kP + models::kGammaOffset;
    sum += std::hypot(g[0] - truth.transl[t].x(), g[1] - truth.transl[t].y());
  }
  return sum / truth.num_frames();
}

TEST(JointImageTerms, ReleasedTermsPullAShiftedHandBack) {
  TempDir dir("joint_image_terms");
  const auto so = exact_box_options(6, models::synth::ShadingModel::kFlat);
  write_synthetic_sequence(dir.path() / "exact", so);
  io::Sequence seq = io::load_sequence(dir.path() / "exact");
  const io::HandTrack truth = *seq.initial.right;
  for (auto& g : seq.initial.right->transl) g.x() += kShift;
  io::write_sequence(dir.path() / "shifted", seq);

  auto c = tiny_train_config(1024);
  c.single.iterations = 60;
  c.single.learn_frame_params = false;  // stage 1 hands the shifted Γ to stage 2
  // ... and keeps the centres where they started: moving them would carry the render to the mask and
  // leave the joint stage nothing to correct.
  c.single.lr_means_init = 1e-12;
  c.single.lr_means_final = 1e-12;
  c.joint.iterations = 60;
  c.joint.batch_frames = -1;     // every frame each step: a deterministic descent
  c.joint.contact_weight = 0.0;  // the image terms alone
  c.joint.lr_transl = 1e-3;
  c.joint.lr_transl_final = 1e-4;

  auto joint_error = [&](const std::string& background, const std::string& normalization, double silhouette) {
    train::ReconstructOptions o;
    o.sequence_dir = dir.path() / "shifted";
    o.models_dir = source_dir() / "data" / "models";
    o.out_dir = dir.path() / (background + "_" + normalization);
    o.config = c;
    o.config.joint.background = background;
    o.config.joint.loss_normalization = normalization;
    o.config.joint.weights.silhouette = silhouette;
    o.quiet = true;
    o.write_outputs = false;
    o.evaluate = false;
    train::reconstruct(o);
    return lateral_error(io::read_tensor_archive(o.out_dir / "checkpoints" / "joint.bin").doubles("right/track"),
                         truth);
  };
  const double released = joint_error("random", "mask", 1.0);
  const double paper = joint_error("black", "image", 0.0);
  std::printf(
      "right hand's lateral Γ error: initial %.2f mm, joint stage with the released terms %.2f mm, with the paper's "
      "wording %.2f mm\n",
      kShift * 1e3, released * 1e3, paper * 1e3);
  // Measured 2026-12-17 (PoCL): 12 -> 3.2 mm (released), 3.8 mm (paper). The bound leaves room for
  // other devices' rounding in a 60-step descent; the two are too close to order reliably.
  EXPECT_LT(released, 0.4 * kShift);
  EXPECT_LT(paper, 0.4 * kShift);
}

}  // namespace
}  // namespace handsplat::test
