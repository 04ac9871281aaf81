// Initial-estimate corruption (include/handsplat/models/synth/noise_model.hpp). Errors are mostly
// constant biases plus slow drifts and per-frame jitter, as a per-frame monocular regressor produces:
// the 2D projection stays roughly right while depth and hand-object contact are wrong.
#include "handsplat/models/synth/noise_model.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>

#include "handsplat/models/object_model.hpp"

namespace handsplat::models::synth {

namespace {

Eigen::Vector3d compose(const Eigen::Vector3d& delta, const Eigen::Vector3d& r) {
  return rotation_to_axis_angle(rodrigues(delta) * rodrigues(r));
}

class Rng {
 public:
  explicit Rng(unsigned long long seed) : gen_(seed) {}
  double n(double sigma) { return sigma * normal_(gen_); }
  double u() { return uniform_(gen_); }
  Eigen::Vector3d n3(double sigma) { return {n(sigma), n(sigma), n(sigma)}; }

 private:
  std::mt19937_64 gen_;
  std::normal_distribution<double> normal_{0.0, 1.0};
  std::uniform_real_distribution<double> uniform_{0.0, 1.0};
};

// A slow sinusoidal drift over the sequence, amplitude `a`.
double drift(double a, double phase, double cycles, int t, int frames) {
  const double s = frames > 1 ? static_cast<double>(t) / (frames - 1) : 0.0;
  return a * std::sin(2 * std::numbers::pi * cycles * s + phase);
}

}  // namespace

io::SequenceState corrupt_estimate(const io::SequenceState& truth, const io::TriMesh& coarse_mesh,
                                   const HandModel& right, const HandModel& left, const NoiseOptions& o) {
  Rng rng(o.seed * 0xD1B54A32D192ED03ull + 777);
  const double L = std::max(0.0, o.level);
  io::SequenceState est = truth;

  // Object first: its centre is where hand-object errors point from.
  std::vector<Eigen::Vector3d> obj_centre;
  if (truth.object) {
    io::ObjectTrack& ob = *est.object;
    ob.mesh = coarse_mesh;
    ob.mesh_file.clear();
    ob.scale = truth.object->scale * std::clamp(1.0 + rng.n(o.object_scale * L), 0.8, 1.2);
    const double dz = rng.n(o.object_depth * L);
    const Eigen::Vector3d rot_bias = rng.n3(o.object_rotation * L);
    const double ph = 6.283 * rng.u();
    const Eigen::Vector3d c_mesh = truth.object->mesh.vertices.colwise().mean().transpose();
    for (int t = 0; t < truth.object->num_frames(); ++t) {
      const auto ts = static_cast<size_t>(t);
      const Eigen::Vector3d c =
          rodrigues(truth.object->rotation[ts]) * (truth.object->scale * c_mesh) + truth.object->translation[ts];
      obj_centre.push_back(c);
      const double z = std::max(c.z(), 0.05);
      const double dz_t = dz + drift(0.4 * o.object_depth * L, ph, 0.7, t, truth.object->num_frames());
      ob.translation[ts] += (dz_t / z) * c + rng.n3(o.jitter_translation * L);
      ob.rotation[ts] = compose(rot_bias + rng.n3(o.jitter_rotation * L), truth.object->rotation[ts]);
    }
  }

  for (io::Agent side : {io::Agent::kRight, io::Agent::kLeft}) {
    const auto& th = truth.hand(side);
    if (!th) continue;
    const HandModel& model = side == io::Agent::kRight ? right : left;
    io::HandTrack& h = *est.hand(side);
    const double dz = rng.n(o.hand_depth * L);
    const double dho = rng.n(o.hand_object * L);
    const double ph1 = 6.283 * rng.u(), ph2 = 6.283 * rng.u();
    const Eigen::Vector3d orient_bias = rng.n3(o.hand_orient * L);
    Eigen::Matrix<double, 45, 1> pose_bias;
    for (int k = 0; k < 45; ++k) pose_bias[k] = rng.n(o.hand_pose * L);
    Eigen::Matrix<double, 10, 1> beta_noise;
    for (int k = 0; k < 10; ++k) beta_noise[k] = rng.n(o.hand_shape * L);
    const int T = th->num_frames();
    for (int t = 0; t < T; ++t) {
      const auto ts = static_cast<size_t>(t);
      HandParams p;
      p.global_orient = th->global_orient[ts];
      p.pose = th->hand_pose[ts];
      p.shape = th->betas[ts];
      p.transl = th->transl[ts];
      const Eigen::Vector3d wrist = model.forward(p).joints21.row(0).transpose();
      Eigen::Vector3d shift = Eigen::Vector3d::Zero();
      // Depth along the viewing ray: the hand keeps its place in the image but is nearer or farther.
      const double dz_t = dz + drift(0.3 * o.hand_depth * L, ph1, 0.9, t, T);
      shift += (dz_t / std::max(wrist.z(), 0.05)) * wrist;
      // Off or into the object, along the direction from its centre to the wrist.
      if (!obj_centre.empty()) {
        const Eigen::Vector3d away = (wrist - obj_centre[ts]).normalized();
        shift += (dho + drift(0.5 * o.hand_object * L, ph2, 1.3, t, T)) * away;
      }
      shift += rng.n3(o.jitter_translation * L);
      // Φ rotates about J_0, so a rotation error turns the hand about its wrist, as regressors do.
      h.global_orient[ts] = compose(orient_bias + rng.n3(o.jitter_rotation * L), th->global_orient[ts]);
      h.transl[ts] = th->transl[ts] + shift;
      for (int k = 0; k < 45; ++k) h.hand_pose[ts][k] += pose_bias[k] + rng.n(o.jitter_rotation * L);
      h.betas[ts] = (th->betas[ts] + beta_noise).cwiseMax(-3.0).cwiseMin(3.0);
    }
    h.vertices.clear();
    h.vertices_file.clear();
  }
  return est;
}

}  // namespace handsplat::models::synth
