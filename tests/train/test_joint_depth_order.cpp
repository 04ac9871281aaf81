// The joint stage's depth-order term end to end (host/train/joint_stage.cpp, train/depth_order.hpp):
// a short synthetic box sequence whose initial hands are exact but for Γ, moved 3 cm further from the
// camera along its axis. Where that puts a hand's visible surface behind the box, the
// box hides it in the render. Stage 1 keeps the parameters (no frame-parameter learning); the joint
// stage runs with the depth order alone (no contact, no image terms: with this test's few Gaussians
// and iterations the image terms move even exact hands by centimetres), so what moves Γ is the term.
// It must bring every such hand forward until its surface is in front of the box again, leave the
// hands it has no say on (the 3 cm put no surface of theirs behind the box) where they are, and leave
// exact hands exactly where they are. The reverse order likewise, with the hands 3 cm nearer; and the
// two orders' shared mean against each order's own, one frame at a time.
#include <gtest/gtest.h>

#include "handsplat/io/sequence.hpp"
#include "handsplat/io/tensor_archive.hpp"
#include "handsplat/models/hand_model.hpp"
#include "handsplat/models/pose_transforms.hpp"
#include "handsplat/train/agent_model.hpp"
#include "handsplat/train/config.hpp"
#include "handsplat/train/depth_order.hpp"
#include "handsplat/train/reconstruct.hpp"
#include "support/synthetic.hpp"
#include "support/temp_dir.hpp"

namespace handsplat::test {
namespace {

constexpr int kP = models::kNumParams;
constexpr double kShift = 0.03;  // m, along the optical axis

struct Pair {
  io::Agent side;
  int frame;
};

Eigen::Vector3d transl_of(const std::vector<double>& track, int t) {
  return Eigen::Map<const Eigen::Vector3d>(track.data() + t * kP + models::kGammaOffset);
}

// The term's unweighted value for one hand in one frame with the hand's parameters from `track`: the
// order in front inside the hand's mask, or with `behind` the order behind where the frame shows the
// object and no hand.
double order_violation(const io::Sequence& seq, io::Agent side, int t, const std::vector<double>& track,
                       bool behind = false) {
  const auto& obj = *seq.initial.object;
  std::vector<double> A(12);
  const Eigen::Matrix3d R = models::rodrigues_d(obj.rotation[t]);
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) A[4 * r + c] = obj.scale * R(r, c);
    A[4 * r + 3] = obj.translation[t][r];
  }
  const auto camera = seq.intrinsics.camera();
  const auto depth = train::posed_mesh_depth(camera, obj.mesh, A);
  const auto p = models::HandParams::from_vector(Eigen::Map<const Eigen::Matrix<double, kP, 1>>(track.data() + t * kP));
  const auto& hand = procedural_hand(side);
  const auto& masks = seq.frames[t].masks;
  cv::Mat occluded = masks[static_cast<size_t>(io::Agent::kObject)].clone();
  for (const auto h : {io::Agent::kRight, io::Agent::kLeft}) occluded.setTo(0, masks[static_cast<size_t>(h)]);
  const auto r =
      train::hand_depth_order(camera, hand.forward(p).vertices, hand.data().faces, masks[static_cast<size_t>(side)],
                              depth, {1.0, 0.0, 1}, occluded, {1.0, 0.0, 1});
  return behind ? r.behind.value : r.loss.value;
}

std::vector<double> track_of(const io::HandTrack& h) { return train::hand_track_values(h).values; }

// Shifts both initial hands of an exact box sequence by `shift` along the optical axis and runs the
// joint stage with one order alone (no contact, no image terms: with this test's few Gaussians and
// iterations the image terms move even exact hands by centimetres), on the shifted sequence and on the
// exact one. Every frame in which the shift breaks the order must be corrected (violation under 5 %
// of the start, Γ at least 5 mm nearer the truth); every other frame, and every exact hand, must not
// move at all. Returns how many hand-frames were corrected.
int expect_order_restored(const std::string& name, double shift, bool behind) {
  TempDir dir(name);
  write_synthetic_sequence(dir.path() / "exact", exact_box_options(6));
  io::Sequence seq = io::load_sequence(dir.path() / "exact");
  const io::Sequence exact = seq;
  for (auto* h : {&*seq.initial.right, &*seq.initial.left})
    for (auto& g : h->transl) g.z() += shift;
  io::write_sequence(dir.path() / "shifted", seq);

  auto c = tiny_train_config(512);
  c.single.iterations = 30;
  c.single.learn_frame_params = false;
  c.joint.iterations = 60;
  c.joint.batch_frames = 2;
  c.joint.contact_weight = 0.0;
  c.joint.weights.ssim = c.joint.weights.vgg = c.joint.weights.mask_in = c.joint.weights.mask_background =
      c.joint.weights.silhouette = 0.0;
  (behind ? c.joint.depth_order_behind_weight : c.joint.depth_order_weight) = 100.0;
  if (behind) c.joint.depth_order_weight = 0.0;
  c.joint.depth_order_keep = 1.0;  // every pixel: this sequence's poses are exact
  auto joint = [&](const std::string& sequence) {
    train::ReconstructOptions o;
    o.sequence_dir = dir.path() / sequence;
    o.models_dir = source_dir() / "data" / "models";
    o.out_dir = dir.path() / (sequence + "_out");
    o.config = c;
    o.quiet = true;
    o.write_outputs = false;
    o.evaluate = false;
    train::reconstruct(o);
    return io::read_tensor_archive(o.out_dir / "checkpoints" / "joint.bin");
  };
  const auto moved = joint("shifted"), kept = joint("exact");
  int corrected = 0;
  for (const auto side : {io::Agent::kRight, io::Agent::kLeft}) {
    const std::string hand = side == io::Agent::kRight ? "right" : "left";
    const auto& truth = side == io::Agent::kRight ? *exact.initial.right : *exact.initial.left;
    const auto exact_track = track_of(truth),
               shifted = track_of(side == io::Agent::kRight ? *seq.initial.right : *seq.initial.left);
    const auto after = moved.doubles(hand + "/track"), after_exact = kept.doubles(hand + "/track");
    for (int t = 0; t < seq.num_frames(); ++t) {
      // Exact hands: the order holds wherever the masks say, so nothing moves.
      EXPECT_EQ(transl_of(after_exact, t), transl_of(exact_track, t)) << hand << " frame " << t;
      const double before = order_violation(seq, side, t, shifted, behind);
      const double error0 = (transl_of(shifted, t) - truth.transl[t]).norm();
      const double error1 = (transl_of(after, t) - truth.transl[t]).norm();
      std::printf("%s frame %d: %s violation %.3g -> %.3g m², |Γ − Γ_true| %.1f -> %.1f mm\n", hand.c_str(), t,
                  behind ? "behind" : "in front", before, order_violation(seq, side, t, after, behind), error0 * 1e3,
                  error1 * 1e3);
      if (before == 0) {
        EXPECT_EQ(transl_of(after, t), transl_of(shifted, t)) << hand << " frame " << t << ": nothing to correct";
        continue;
      }
      ++corrected;
      // About 20 steps per frame (60 iterations of 2 of 6 frames) at 1e-3: measured 0 to 1.5 % of the
      // start left (a residual gap under 1 mm), against an untouched 100 %.
      EXPECT_LT(order_violation(seq, side, t, after, behind), 0.05 * before) << hand << " frame " << t;
      // Measured 11 to 16 mm: it stops where the order just holds, short of the truth (the rest is the
      // image terms' work).
      EXPECT_LT(error1, error0 - 5e-3) << hand << " frame " << t << ": it must move towards the truth";
    }
  }
  return corrected;
}

TEST(JointDepthOrder, HiddenHandsComeBackInFront) {
  // 3 cm further: where that puts a hand's visible surface behind the box, the box hides it.
  EXPECT_GE(expect_order_restored("joint_depth_order", kShift, false), 4)
      << "the shift must hide hands behind the box in several frames for the test to mean anything";
}

// The reverse order: the hands 3 cm nearer the camera. Where the box hides part of a hand in the frame,
// that part now lies in front of the box; the behind term alone must send it back behind.
TEST(JointDepthOrder, HandsDrawnOverTheObjectGoBackBehind) {
  // Measured: the left hand in frames 4 and 5 (30 -> 18.5 and 14.9 mm); the box hides no other hand.
  EXPECT_GE(expect_order_restored("joint_depth_order_behind", -kShift, true), 2)
      << "the shift must draw hands over the box in some frames for the test to mean anything";
}

// Both orders on at once: one mean over the kept cells of both, each cell weighted by its order's λ,
// so the combined value and dL/dΓ are each order's own (its mean over its cells) times its share of
// the cells; a front order of weight 0 has no vote.
TEST(JointDepthOrder, BothOrdersShareOneMeanOverTheirCells) {
  TempDir dir("joint_depth_order_votes");
  write_synthetic_sequence(dir.path() / "exact", exact_box_options(6));
  const io::Sequence seq = io::load_sequence(dir.path() / "exact");
  const auto camera = seq.intrinsics.camera();
  const auto& obj = *seq.initial.object;
  int checked = 0;
  for (int t = 0; t < seq.num_frames(); ++t) {
    std::vector<double> A(12);
    const Eigen::Matrix3d R = models::rodrigues_d(obj.rotation[t]);
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) A[4 * r + c] = obj.scale * R(r, c);
      A[4 * r + 3] = obj.translation[t][r];
    }
    const auto depth = train::posed_mesh_depth(camera, obj.mesh, A);
    const auto& masks = seq.frames[t].masks;
    cv::Mat occluded = masks[static_cast<size_t>(io::Agent::kObject)].clone();
    for (const auto h : {io::Agent::kRight, io::Agent::kLeft}) occluded.setTo(0, masks[static_cast<size_t>(h)]);
    // The left hand 3 cm nearer: in front where its mask is, and drawn over the box where it hides.
    auto track = track_of(*seq.initial.left);
    track[t * kP + models::kGammaOffset + 2] -= 0.03;
    const auto p =
        models::HandParams::from_vector(Eigen::Map<const Eigen::Matrix<double, kP, 1>>(track.data() + t * kP));
    const auto& hand = procedural_hand(io::Agent::kLeft);
    const auto v = hand.forward(p).vertices;
    const auto& mask = masks[static_cast<size_t>(io::Agent::kLeft)];
    const ops::DepthOrderOptions front{100.0, 0.04, 1}, back{300.0, 0.0, 1};
    const auto f = train::hand_depth_order(camera, v, hand.data().faces, mask, depth, front);
    const auto b = train::hand_depth_order(camera, v, hand.data().faces, mask, depth, {0.0, 0.04, 1}, occluded, back);
    const auto both = train::hand_depth_order(camera, v, hand.data().faces, mask, depth, front, occluded, back);
    if (f.loss.kept == 0 || b.behind.kept == 0 || b.behind.value == 0) continue;
    ++checked;
    const double kf = f.loss.kept, kb = b.behind.kept;
    EXPECT_EQ(b.loss.value, 0.0) << "frame " << t << ": a front order of weight 0 adds nothing";
    EXPECT_NEAR(both.loss.value + both.behind.value, (kf * f.loss.value + kb * b.behind.value) / (kf + kb),
                1e-12 * (f.loss.value + b.behind.value))
        << "frame " << t;
    const Eigen::Vector3d want = (kf * f.v_transl + kb * b.v_transl) / (kf + kb);
    EXPECT_LT((both.v_transl - want).norm(), 1e-9 * want.norm() + 1e-15) << "frame " << t;
  }
  EXPECT_GE(checked, 1) << "some frame must have cells of both orders for the test to mean anything";
}

}  // namespace
}  // namespace handsplat::test
