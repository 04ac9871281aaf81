// L_contact of seed paper eq. 8 (λ8 = 1.0), on the host (a few vectors per frame):
//   kTranslation:   λ8 Σ_t Σ_{x∈{l,r}} ‖Γ_o^t − Γ_x^t‖₂   (the paper), gradient for Γ_o, Γ_l, Γ_r;
//     ‖·‖₂ is not differentiable where the translations coincide: its gradient is defined as 0 there.
//   kWristToBoxCentre: λ8 Σ_t Σ_x ‖J_x^t − c^t‖²  (the authors' released code), J_x the wrist joint,
//     c the centre of the axis-aligned bounding box of the object's Gaussians in frame t; gradient
//     for the wrists, for c, and for the Gaussian positions (each axis: half to the min, half to
//     the max point, the first one on ties).
// Either variant takes an optional per-frame multiplier of each hand's summand (left_scale,
// right_scale; empty = 1 everywhere), so a caller can hand some (frame, hand) pairs to another term.
// Partners: tests/ops/test_loss_contact.cpp, docs/losses.md.
#pragma once

#include <Eigen/Core>
#include <vector>

namespace handsplat::ops {

enum class ContactVariant { kTranslation, kWristToBoxCentre };

struct ContactOptions {
  ContactVariant variant = ContactVariant::kTranslation;
  double weight = 1.0;  // λ8
};

// One entry per frame of the batch. kTranslation reads the *_transl fields, kWristToBoxCentre the
// wrists and object_points ([n, 3] per frame, n >= 1).
struct ContactInput {
  std::vector<Eigen::Vector3d> object_transl, left_transl, right_transl;  // [T] Γ_o, Γ_l, Γ_r per frame
  std::vector<Eigen::Vector3d> left_wrist, right_wrist;                   // [T] J_l, J_r per frame
  std::vector<std::vector<float>> object_points;                          // [T][n, 3] the object's Gaussians
  std::vector<double> left_scale, right_scale;  // [T] or empty: each hand's summand × this (finite, >= 0)
};

struct ContactResult {
  double value = 0.0;  // weighted (λ8 included)
  // d value / d input, same shapes as the fields read (the others stay empty).
  std::vector<Eigen::Vector3d> object_transl, left_transl, right_transl;  // [T]
  std::vector<Eigen::Vector3d> left_wrist, right_wrist, box_centre;       // [T] (box_centre: d value / d c)
  std::vector<std::vector<float>> object_points;                          // [T][n, 3]
};

// Throws std::invalid_argument naming the field when frame counts differ, points are malformed or a
// scale is negative or not finite.
ContactResult contact_loss(const ContactInput& input, const ContactOptions& options = {});

}  // namespace handsplat::ops
