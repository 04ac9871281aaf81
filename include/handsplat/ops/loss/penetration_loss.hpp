// Penetration of the hands into the object, one frame, on the host:
//   L = λ Σ_i relu(−d_world(x_i))²,   d_world(x) = s · d_canonical(Rᵀ (x − Γ_o) / s),
// x_i the hands' posed Gaussian centres, d_canonical the object's canonical mesh SDF (ops::SdfGrid),
// the object posed as X_world = s R X_canonical + Γ_o. dL/dx_i = −2λ relu(−d_world) R ∇d_canonical;
// points on or outside the surface give exactly 0 and zero gradient, so hands that do not sink into
// the object feel nothing. Partners: host/ops/loss/penetration_loss.cpp, ops/loss/sdf_grid.hpp,
// tests/ops/test_loss_penetration.cpp, host/train/joint_stage.cpp, docs/losses.md.
#pragma once

#include <Eigen/Core>
#include <vector>

#include "handsplat/ops/loss/sdf_grid.hpp"

namespace handsplat::ops {

struct PenetrationOptions {
  double weight = 1.0;  // λ
};

struct PenetrationInput {
  std::vector<float> points;                               // [n, 3] world positions
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();  // R(Φ_o)
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();   // Γ_o
  double scale = 1.0;                                      // s
};

struct PenetrationResult {
  double value = 0.0;          // weighted (λ included)
  std::vector<double> points;  // dvalue/dpoints [n, 3]
  int inside = 0;              // points strictly inside
  double max_depth = 0.0;      // deepest point's depth below the surface (metres), 0 when none
};

// Throws std::invalid_argument naming the field: points not a multiple of 3 or not finite (index and
// value), a non-finite pose, a scale not > 0, an empty grid.
PenetrationResult penetration_loss(const SdfGrid& sdf, const PenetrationInput& input,
                                   const PenetrationOptions& options = {});

}  // namespace handsplat::ops
