// Contact in depth, one hand, one frame, on the host (joint.ray_contact_weight):
//   f(t) = min_i d_world(x_i + t u),   L = λ t*²,   dL/dΓ = −2λ t* u,
// x_i the hand's posed points (the joint stage passes its mesh's vertices), u a unit direction (the
// joint stage passes the hand's viewing ray, and applies the term as its proximal step: Adam scales
// each coordinate of Γ on its own, so as a gradient a pull along an oblique ray moved hands about as
// far sideways as in depth), d_world the object's signed distance as the penetration term poses it
// (ops/loss/penetration_loss.hpp), and t* the shift along u that puts the hand in contact:
//   - where the hand is inside the object by at least `hold` (f(0) ≤ −hold) nothing: a grasp's fingers
//     sink into a coarse object mesh by centimetres, so "out of it" is no target;
//   - where it is inside by less (−hold < f(0) ≤ 0): the nearer way out, the first root on either side
//     (so contact is a two-sided rest, and Adam's momentum does not carry a hand on into the object);
//   - where it is off the object and can touch it along u (some f(t) ≤ 0 within `span`): the first
//     root on either side of t = 0, the nearer one (the front face for a hand in front of the object,
//     the back face for one behind it);
//   - where it cannot, but comes within `reach` of it (a hand beside the object in the image): the
//     middle of the stretch of t where f stays within `plateau` of its minimum (beside a box's side
//     face f is flat over the box's depth; beside a cylinder the stretch is its axis's depth);
//   - otherwise (no root within `span` and farther than the reach) nothing: L = 0, zero gradient.
// A monocular frame fixes where a hand is in the image far better than how far away it is; this term
// moves a hand along one direction alone and says where contact puts it. t* is the target of each step,
// recomputed at the current pose (as ICP's correspondences are), so the gradient is exact along u
// (t*(Γ + εu) = t* − ε: L is quadratic along u) and zero across it by construction. Partners:
// host/ops/loss/ray_contact_loss.cpp, tests/ops/test_loss_ray_contact.cpp,
// host/train/joint_stage.cpp, docs/losses.md.
#pragma once

#include <Eigen/Core>
#include <limits>

#include "handsplat/ops/loss/penetration_loss.hpp"
#include "handsplat/ops/loss/sdf_grid.hpp"

namespace handsplat::ops {

struct RayContactOptions {
  double weight = 1.0;     // λ
  double reach = 0.08;     // m: a hand whose closest approach along the ray stays farther feels nothing
  double span = 0.15;      // m searched each way along the ray
  double step = 0.002;     // m between the search's samples of f (roots and stretch ends are then bisected)
  double plateau = 0.002;  // m above the minimum that still counts as the closest approach
  double hold = 0.005;     // m: a hand inside by less is pushed back out to the surface, deeper let go
};

struct RayContactResult {
  double value = 0.0;                                // weighted (λ included)
  Eigen::Vector3d transl = Eigen::Vector3d::Zero();  // dvalue/dΓ, along `ray` only
  Eigen::Vector3d ray = Eigen::Vector3d::Zero();     // u, as given
  bool active = false;                               // a target was found
  bool touches = false;                              // the target is a root of f (contact), not a closest approach
  double shift = 0.0;                                // t* (m, + = along u); 0 when inactive
  // min of f over the samples taken (m): the whole span when there is no root, else out to the root
  double closest = std::numeric_limits<double>::infinity();
  double gap = std::numeric_limits<double>::infinity();  // f(0) (m)
};

// Throws std::invalid_argument naming the field: points not a multiple of 3, empty or not finite (index
// and value), a non-finite pose, a scale not > 0, a direction not a finite unit vector, a weight < 0, a
// reach, span, step or plateau not finite and > 0, a hold < 0, a span over 1000 steps, an empty grid.
RayContactResult ray_contact_loss(const SdfGrid& sdf, const PenetrationInput& input, const Eigen::Vector3d& direction,
                                  const RayContactOptions& options = {});

}  // namespace handsplat::ops
