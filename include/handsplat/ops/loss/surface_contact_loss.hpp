// Contact with the object's surface, one hand, one frame, on the host (joint.contact "surface"):
//   d* = min_i d_world(x_i),   L = λ d*²  when 0 < d* < reach,  else 0,
// x_i the hand's posed Gaussian centres and d_world the object's signed distance as the penetration
// term poses it (ops/loss/penetration_loss.hpp). Eq. 8 and the released wrist-to-box-centre term pull
// a hand towards a point inside the object, so a hand already touching it is dragged in (or behind
// it); this term pulls only the hand's nearest point, only onto the surface, and lets go at contact,
// leaving the inside to the penetration term. `reach` keeps hands that have let go of the object (the
// synthetic scripts back them off by 8 cm) from being pulled back. dL/dx_{i*} = 2λ d* R ∇d_c at the
// nearest point i* alone. Partners: host/ops/loss/surface_contact_loss.cpp,
// tests/ops/test_loss_surface_contact.cpp, host/train/joint_stage.cpp, docs/losses.md.
#pragma once

#include "handsplat/ops/loss/penetration_loss.hpp"
#include "handsplat/ops/loss/sdf_grid.hpp"

namespace handsplat::ops {

struct SurfaceContactOptions {
  double weight = 1.0;  // λ
  double reach = 0.03;  // m: nearest distances at or beyond it feel nothing
};

struct SurfaceContactResult {
  double value = 0.0;          // weighted (λ included)
  std::vector<double> points;  // dvalue/dpoints [n, 3], non-zero at the nearest point alone
  double nearest = 0.0;        // d* (metres; negative when a point is inside), +inf for no points
  int nearest_index = -1;
};

// Throws std::invalid_argument naming the field: points not a multiple of 3 or not finite (index and
// value), a non-finite pose, a scale not > 0, a weight < 0, a reach not > 0, an empty grid.
SurfaceContactResult surface_contact_loss(const SdfGrid& sdf, const PenetrationInput& input,
                                          const SurfaceContactOptions& options = {});

}  // namespace handsplat::ops
