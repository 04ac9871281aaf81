// The joint stage's penetration term end to end (host/train/joint_stage.cpp, ops/loss/penetration_loss):
// a short synthetic sequence with exact initial parameters (noise 0) whose stage 1 keeps them (no
// frame-parameter learning), then a joint stage with eq. 8, which only shortens the hand-object
// distance: alone it pulls the hands' Γ into the object; with the penetration term the hands stay as
// far out as the exact ones were, with Γ moving alone (cached poses) and with Φ too (the centres'
// gradients through the decoders). Depth is measured on the posed hand meshes against the object's
// initial mesh, the surface the term uses. Then the surface contact with the wrist pull beyond its
// reach (joint.contact "surface_or_wrist"), and the contact in depth (joint.ray_contact_weight).
#include <gtest/gtest.h>

#include "handsplat/io/sequence.hpp"
#include "handsplat/io/tensor_archive.hpp"
#include "handsplat/models/hand_model.hpp"
#include "handsplat/models/pose_transforms.hpp"
#include "handsplat/models/synth/generator.hpp"
#include "handsplat/ops/loss/penetration_loss.hpp"
#include "handsplat/train/agent_model.hpp"
#include "handsplat/train/config.hpp"
#include "handsplat/train/reconstruct.hpp"
#include "support/synthetic.hpp"
#include "support/temp_dir.hpp"

namespace handsplat::test {
namespace {

constexpr int kP = models::kNumParams;
// The term acts on the hands' Gaussian centres, which stage 1 moves off the mesh a little, and
// balances against eq. 8: the mesh may end a fraction of a millimetre deeper than the exact one.
constexpr double kHeldSlack = 0.5e-3;

struct Depth {
  double sum2 = 0;  // Σ over frames and hand vertices of relu(−d)² (m²)
  double max = 0;   // deepest vertex (m)
};

// The hands' mesh vertices inside the object's initial mesh, for per-frame tracks [T, kP] (hands) and
// [T, 6] (object Φ, Γ).
Depth depth_of(const io::Sequence& seq, const ops::SdfGrid& sdf, const std::vector<double>& right,
               const std::vector<double>& left, const std::vector<double>& object) {
  Depth d;
  const double scale = seq.initial.object->scale;
  for (int t = 0; t < seq.num_frames(); ++t) {
    ops::PenetrationInput in;
    in.scale = scale;
    in.rotation = models::rodrigues_d({object[t * 6], object[t * 6 + 1], object[t * 6 + 2]});
    in.translation = {object[t * 6 + 3], object[t * 6 + 4], object[t * 6 + 5]};
    for (auto [side, track] : {std::pair{io::Agent::kRight, &right}, {io::Agent::kLeft, &left}}) {
      const auto p =
          models::HandParams::from_vector(Eigen::Map<const Eigen::Matrix<double, kP, 1>>(track->data() + t * kP));
      const auto v = procedural_hand(side).forward(p).vertices;
      in.points.clear();
      for (Eigen::Index i = 0; i < v.rows(); ++i)
        for (int c = 0; c < 3; ++c) in.points.push_back(static_cast<float>(v(i, c)));
      const auto r = ops::penetration_loss(sdf, in);
      d.sum2 += r.value;
      d.max = std::max(d.max, r.max_depth);
    }
  }
  return d;
}

std::vector<double> initial_hand(const io::HandTrack& h) { return train::hand_track_values(h).values; }

// Both stages on the sequence in `seq_dir` with `config`, without outputs or evaluation: the joint
// stage's checkpoint (every agent's track).
io::TensorArchive joint_result(const std::filesystem::path& seq_dir, const train::TrainConfig& config,
                               const std::filesystem::path& out_dir) {
  auto o = quiet_run_options(seq_dir, out_dir, config);
  o.evaluate = false;
  train::reconstruct(o);
  return io::read_tensor_archive(out_dir / "checkpoints" / "joint.bin");
}

TEST(JointPenetration, ExactHandsStayOutOfTheObject) {
  TempDir dir("joint_penetration");
  const auto so = exact_box_options(6);
  write_synthetic_sequence(dir.path() / "seq", so);
  const io::Sequence seq = io::load_sequence(dir.path() / "seq");
  const auto& obj = *seq.initial.object;
  const ops::SdfGrid sdf(obj.mesh.vertices, obj.mesh.faces, {64, 2});

  auto c = tiny_train_config(512);
  c.single.iterations = 6;
  c.single.learn_frame_params = false;  // stage 1 hands the exact parameters to stage 2
  c.joint.iterations = 30;
  c.joint.batch_frames = 2;
  c.joint.contact = "translation";  // eq. 8
  c.joint.contact_weight = 1.0;

  std::vector<double> object0;
  for (int t = 0; t < seq.num_frames(); ++t)
    for (const auto* v : {&obj.rotation[t], &obj.translation[t]})
      object0.insert(object0.end(), v->data(), v->data() + 3);
  const Depth exact = depth_of(seq, sdf, initial_hand(*seq.initial.right), initial_hand(*seq.initial.left), object0);

  auto joint_depth = [&](double penetration_weight, const std::string& name, bool learn_global_orient = false) {
    auto config = c;
    config.joint.penetration_weight = penetration_weight;
    config.joint.learn_global_orient = learn_global_orient;
    const auto a = joint_result(dir.path() / "seq", config, dir.path() / name);
    return depth_of(seq, sdf, a.doubles("right/track"), a.doubles("left/track"), a.doubles("object/track"));
  };
  const Depth pulled = joint_depth(0.0, "eq8");
  const Depth held = joint_depth(1e4, "eq8_penetration");
  // With Φ moving too, the centres' gradients go through the decoders (no pose cache).
  const Depth held_orient = joint_depth(1e4, "eq8_penetration_orient", true);
  std::printf(
      "hand vertices inside the object: exact Σd² %.3g m², max %.2f mm; eq. 8 alone %.3g m², %.2f mm; "
      "with the penetration term %.3g m², %.2f mm (with Φ too: %.3g m², %.2f mm)\n",
      exact.sum2, exact.max * 1e3, pulled.sum2, pulled.max * 1e3, held.sum2, held.max * 1e3, held_orient.sum2,
      held_orient.max * 1e3);
  // The test means something only if eq. 8 does push the hands in.
  EXPECT_GT(pulled.max, exact.max + 1e-3);
  EXPECT_LE(held.max, exact.max + kHeldSlack);
  EXPECT_LE(held.sum2, exact.sum2);
  EXPECT_LE(held_orient.max, exact.max + kHeldSlack);
  EXPECT_LE(held_orient.sum2, exact.sum2);
}

// joint.contact "surface_or_wrist": a hand within the reach of the object's surface gets the surface
// term alone, one beyond it the wrist-to-box-centre pull. The exact right hand is on the box or a few
// cm off it; the left is moved 50 cm sideways, out of reach, and the image terms are off, so contact is
// all that moves Γ. "surface" leaves the far hand where it is (no term reaches it); "surface_or_wrist" pulls it in and
// gives the right hand exactly what "surface" gives it.
// The exact box sequence of 6 frames with one hand's initial Γ moved by `shift` in every frame, written
// to dir/seq (the exact one to dir/exact); returns it as written.
io::Sequence exact_box_with_hand_moved(const TempDir& dir, io::Agent side, const Eigen::Vector3d& shift) {
  write_synthetic_sequence(dir.path() / "exact", exact_box_options(6));
  io::Sequence seq = io::load_sequence(dir.path() / "exact");
  for (auto& g : seq.initial.hand(side)->transl) g += shift;
  io::write_sequence(dir.path() / "seq", seq);
  return seq;
}

// A short run whose stage 1 hands the initial parameters to stage 2 untouched.
train::TrainConfig joint_only_config(int iterations, int batch_frames) {
  auto c = tiny_train_config(512);
  c.single.iterations = 6;
  c.single.learn_frame_params = false;
  c.joint.iterations = iterations;
  c.joint.batch_frames = batch_frames;
  return c;
}

TEST(JointContact, SurfaceOrWristPullsOnlyTheHandsBeyondReach) {
  TempDir dir("joint_contact");
  const Eigen::Vector3d away(0.5, 0, 0);
  const io::Sequence seq = exact_box_with_hand_moved(dir, io::Agent::kLeft, away);

  auto c = joint_only_config(40, 2);
  c.joint.contact_weight = 5.0;
  c.joint.contact_reach = 0.1;  // the right hand is within it in every frame, the left in none
  c.joint.weights.ssim = c.joint.weights.vgg = c.joint.weights.mask_in = c.joint.weights.mask_background = 0;
  c.joint.depth_order_weight = 0;
  c.joint.penetration_weight = 0;

  c.joint.contact = "surface";
  const auto surface = joint_result(dir.path() / "seq", c, dir.path() / "surface");
  c.joint.contact = "surface_or_wrist";
  const auto either = joint_result(dir.path() / "seq", c, dir.path() / "surface_or_wrist");

  const auto left0 = initial_hand(*seq.initial.left), right0 = initial_hand(*seq.initial.right);
  const auto surface_left = surface.doubles("left/track"), surface_right = surface.doubles("right/track");
  const auto either_left = either.doubles("left/track"), either_right = either.doubles("right/track");
  const auto gamma = [](const std::vector<double>& track, int t) {
    return Eigen::Vector3d(Eigen::Map<const Eigen::Vector3d>(track.data() + t * kP + models::kGammaOffset));
  };
  double far_moved = 0, pulled_in = 0, near_moved = 0;
  for (int t = 0; t < seq.num_frames(); ++t) {
    far_moved = std::max(far_moved, (gamma(surface_left, t) - gamma(left0, t)).norm());
    // Positive where the left hand came back towards the box along the 50 cm it was moved.
    pulled_in += -(gamma(either_left, t) - gamma(left0, t)).dot(away.normalized());
    near_moved = std::max(near_moved, (gamma(surface_right, t) - gamma(right0, t)).norm());
  }
  pulled_in /= seq.num_frames();
  std::printf(
      "left hand 50 cm off: moved %.2f mm by \"surface\", pulled in %.2f mm on average by "
      "\"surface_or_wrist\"; the right hand, near the box, moved up to %.3f mm by either\n",
      far_moved * 1e3, pulled_in * 1e3, near_moved * 1e3);
  EXPECT_EQ(far_moved, 0.0);
  EXPECT_GT(pulled_in, 1e-3);
  EXPECT_GT(near_moved, 0.0);              // the surface term does act on the grasping hand...
  EXPECT_EQ(either_right, surface_right);  // ...and alone, in both
}

}  // namespace
}  // namespace handsplat::test

namespace handsplat::test {
namespace {

// joint.ray_contact_weight end to end: the exact right hand moved 3 cm towards the camera along the
// optical axis in every frame; the image terms, eq. 8 and the depth order off, so the contact in depth
// (its proximal step) is all that moves Γ. Every hand-frame off the box moves along its viewing ray
// towards contact (to it where it can touch the box along the ray, beside it otherwise) and not across
// the ray, and every hand-frame inside the box past the hold (the right hand where it was behind the
// box) keeps its Γ.
TEST(JointContact, RayContactMovesHandsInDepthAlone) {
  TempDir dir("joint_ray_contact");
  // The camera of the synthetic sequences looks along +z.
  const Eigen::Vector3d axis = Eigen::Vector3d::UnitZ();
  const io::Sequence seq = exact_box_with_hand_moved(dir, io::Agent::kRight, -0.03 * axis);
  ASSERT_LT((seq.intrinsics.camera().rotation().row(2).transpose() - axis).norm(), 1e-12);

  auto c = joint_only_config(60, -1);
  c.joint.lr_transl = 1e-3;
  c.joint.contact_weight = 0;
  c.joint.weights.ssim = c.joint.weights.vgg = c.joint.weights.mask_in = c.joint.weights.mask_background = 0;
  c.joint.weights.silhouette = 0;
  c.joint.depth_order_weight = c.joint.depth_order_behind_weight = 0;
  c.joint.penetration_weight = 0;
  c.joint.ray_contact_weight = 50;
  const auto a = joint_result(dir.path() / "seq", c, dir.path() / "ray");

  const auto gamma = [](const std::vector<double>& track, int t) {
    return Eigen::Vector3d(Eigen::Map<const Eigen::Vector3d>(track.data() + t * kP + models::kGammaOffset));
  };
  const auto& obj = *seq.initial.object;
  const ops::SdfGrid sdf(obj.mesh.vertices, obj.mesh.faces, {c.joint.penetration_grid, 2});
  // The hand mesh's nearest vertex to the box's surface in frame t (negative inside), as the term sees it.
  const auto nearest = [&](const std::vector<double>& track, io::Agent side, int t) {
    ops::PenetrationInput in;
    in.scale = obj.scale;
    in.rotation = models::rodrigues_d(obj.rotation[t]);
    in.translation = obj.translation[t];
    const auto p =
        models::HandParams::from_vector(Eigen::Map<const Eigen::Matrix<double, kP, 1>>(track.data() + t * kP));
    const auto v = procedural_hand(side).forward(p).vertices;
    double d = 1e9;
    for (Eigen::Index i = 0; i < v.rows(); ++i) {
      const Eigen::Vector3d x = v.row(i).transpose();
      d = std::min(d, in.scale * sdf.sample(in.rotation.transpose() * (x - in.translation) / in.scale).distance);
    }
    return d;
  };
  const auto right0 = initial_hand(*seq.initial.right), left0 = initial_hand(*seq.initial.left);
  const auto right = a.doubles("right/track"), left = a.doubles("left/track");
  int kept = 0, closer = 0;
  for (int t = 0; t < seq.num_frames(); ++t) {
    for (auto [side, before, after] :
         {std::tuple{io::Agent::kRight, &right0, &right}, {io::Agent::kLeft, &left0, &left}}) {
      const Eigen::Vector3d d = gamma(*after, t) - gamma(*before, t);
      const double d0 = nearest(*before, side, t), d1 = nearest(*after, side, t);
      std::printf("frame %d %s: nearest %.2f -> %.2f mm, moved %.2f mm in depth\n", t,
                  side == io::Agent::kRight ? "right" : "left", d0 * 1e3, d1 * 1e3, d.dot(axis) * 1e3);
      // Nothing across the hand's viewing ray (through its vertices' mean): its place in the image holds.
      const auto p =
          models::HandParams::from_vector(Eigen::Map<const Eigen::Matrix<double, kP, 1>>(before->data() + t * kP));
      const Eigen::Vector3d mean = procedural_hand(side).forward(p).vertices.colwise().mean().transpose();
      const Eigen::Vector3d u = (mean - seq.intrinsics.camera().centre()).normalized();
      EXPECT_LT((d - d.dot(u) * u).norm(), 1e-9) << "frame " << t;
      if (d0 <= -c.joint.ray_contact_hold) {
        // Inside past the hold (the right hand moved into the box where it was behind it): let go.
        EXPECT_EQ(d.norm(), 0.0) << "frame " << t;
        ++kept;
      } else {
        // Off the box: moved towards contact, and not more than Adam's last steps past it.
        EXPECT_LT(std::abs(d1), std::abs(d0)) << "frame " << t;
        EXPECT_GT(d1, -5e-3) << "frame " << t;
        closer += d.norm() > 1e-4;
      }
    }
  }
  EXPECT_GT(kept, 0);
  EXPECT_GE(closer, 6);
}

}  // namespace
}  // namespace handsplat::test
