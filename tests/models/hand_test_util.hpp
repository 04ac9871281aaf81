// Shared helpers of the hand model tests: a random dense toy model (every blend term active), random
// parameters, and the bundled procedural models. Used by test_hand_model.cpp and test_procedural_hand.cpp.
#pragma once

#include <cstdlib>
#include <filesystem>
#include <random>

#include "handsplat/models/hand_model.hpp"

namespace handsplat::test {

inline std::filesystem::path source_dir() {
  const char* s = std::getenv("HANDSPLAT_SOURCE_DIR");
  return s ? std::filesystem::path(s) : std::filesystem::path(".");
}

inline models::HandModel procedural_hand(bool right) {
  return models::HandModel::load(source_dir() / "data" / "models" / (right ? "procedural_right" : "procedural_left"));
}

// V vertices with random template, regressor, weights and dense shape/pose blend shapes, so that no term of the
// forward pass or its Jacobian is zero by construction.
inline models::HandModelData random_hand_data(int V, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0), pos(0.05, 1.0);
  models::HandModelData d;
  d.name = "random";
  d.v_template.resize(V, 3);
  for (int i = 0; i < V; ++i)
    for (int c = 0; c < 3; ++c) d.v_template(i, c) = 0.1 * u(rng);
  d.faces.resize(V - 2, 3);
  for (int f = 0; f < V - 2; ++f) d.faces.row(f) << f, f + 1, f + 2;
  d.j_regressor.resize(models::kNumJoints, V);
  d.weights.resize(V, models::kNumJoints);
  for (int k = 0; k < models::kNumJoints; ++k)
    for (int i = 0; i < V; ++i) d.j_regressor(k, i) = pos(rng);
  for (int i = 0; i < V; ++i)
    for (int k = 0; k < models::kNumJoints; ++k) d.weights(i, k) = pos(rng);
  for (int k = 0; k < models::kNumJoints; ++k) d.j_regressor.row(k) /= d.j_regressor.row(k).sum();
  for (int i = 0; i < V; ++i) d.weights.row(i) /= d.weights.row(i).sum();
  d.shapedirs.resize(3 * V, models::kNumShape);
  d.posedirs.resize(3 * V, models::kNumPoseFeatures);
  for (Eigen::Index i = 0; i < d.shapedirs.size(); ++i) d.shapedirs.data()[i] = 0.01 * u(rng);
  for (Eigen::Index i = 0; i < d.posedirs.size(); ++i) d.posedirs.data()[i] = 0.01 * u(rng);
  for (int i = 0; i < models::kNumPose; ++i) d.hands_mean(i) = 0.3 * u(rng);
  for (int i = 0; i < models::kNumFingertips; ++i) d.fingertip_ids[i] = V - 1 - 2 * i;
  return d;
}

inline models::HandParams random_params(std::mt19937& rng, double pose_scale = 0.5) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  models::HandParams p;
  for (int i = 0; i < 3; ++i) p.global_orient(i) = 1.5 * u(rng);
  for (int i = 0; i < models::kNumPose; ++i) p.pose(i) = pose_scale * u(rng);
  for (int i = 0; i < models::kNumShape; ++i) p.shape(i) = 1.5 * u(rng);
  for (int i = 0; i < 3; ++i) p.transl(i) = 0.3 * u(rng);
  return p;
}

}  // namespace handsplat::test
