// The released code's temporal terms on a hand's per-frame parameters (bigs/losses/loss.py
// j3d_smt_reg, rot_smt_reg, pose_smt_reg), against the neighbouring frame n(t) = t − 1 (t + 1 for
// the first frame), so a frame whose image says little keeps close to its neighbour:
//   joints:        λj Σ_j mean_xyz |J_j(t) − J⁰_j(n(t))|   J⁰ the initial estimate's joints (fixed)
//   global_orient: λΦ Σ_xyz |Φ(t) − Φ(n(t))|               both rows move (as the released code's graph)
//   pose:          λθ Σ_j mean_xyz |θ_j(t) − θ_j(n(t))|     15 joints, both rows move
// The L1 subgradient at a tie is 0. Partners: host/train/temporal_terms.cpp, tests/train/test_temporal_terms.cpp.
#pragma once

#include <vector>

#include "handsplat/models/hand_model.hpp"

namespace handsplat::train {

using Joints21 = Eigen::Matrix<double, models::kNumJoints21, 3, Eigen::RowMajor>;

struct TemporalWeights {
  double joints = 0.0, global_orient = 0.0, pose = 0.0;
  bool any() const { return joints > 0 || global_orient > 0 || pose > 0; }
};

struct TemporalValue {
  double joints = 0.0, global_orient = 0.0, pose = 0.0;  // weighted
};

// The neighbour of frame t in a sequence of `frames` (>= 2).
int temporal_neighbour(int t, int frames);

// Terms of frame t of `track` ([frames, 61] row-major, HandParams::to_vector order) and their
// gradients, added into grad (same shape). joints_t and jac are the hand model's output and
// Jacobians at row t; initial_joints[s] the initial estimate's 21 joints of frame s. Needs frames >= 2.
TemporalValue temporal_terms(const std::vector<double>& track, int frames, int t, const Joints21& joints_t,
                             const models::HandJacobians& jac, const std::vector<Joints21>& initial_joints,
                             const TemporalWeights& weights, std::vector<double>& grad);

}  // namespace handsplat::train
