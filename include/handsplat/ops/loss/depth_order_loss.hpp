// Depth order of one hand against the object, one frame, on the host (joint.depth_order_weight):
// where the frame's mask says the hand is visible and the object's surface lies under the same pixel,
// the hand's visible surface must be in front of the object's; with `behind` (joint.depth_order_behind_weight),
// where the frame shows the object over pixels the hand's surface covers, that surface must be behind it.
//   L = λ / |K| Σ_{c ∈ K} relu(g_c)²,   g_c = z_{i*(c)} − Z_o(p_{i*(c)}) + m   (behind: Z_o(p_{i*(c)}) − z_{i*(c)} +
//   m),
// K the ⌈keep · |C|⌉ cells of C with the smallest g (the hand's surface most in front), C the cells (cell × cell
// pixels) holding at least one candidate: a hand point x_i (camera-space z_i, pixel p_i, z_i > near) whose pixel has
// mask = 1 and a finite object depth Z_o; i*(c) the candidate of cell c nearest the camera (smallest z, ties: lowest
// index), standing for the hand's visible surface there; m a margin (m). A hand placed behind the object is hidden in
// the render, so the image terms give it no gradient at all; this term is what brings it back in front. `keep` < 1
// makes it judge the hand as a whole: with keep = ½ a hand counts as in front once half its cells are, so a few
// fingertips that a wrong finger pose curls behind the object (true hands' masks there come from
// other fingers) do not push the whole hand off the object.
// Z_o, the cell assignment and K are piecewise constant in the points, so the only non-zero derivative
// is dL/dz_{i*(c)} = ±2λ/|K| relu(g_c) for c ∈ K (− behind), mapped to the points' frame by the camera's rotation.
// Depth along the optical axis rather than range along each ray, on purpose: Adam scales each component of Γ on its
// own, so a gradient along the rays (x and y small but not zero) moved hands about as far sideways as forward
// (measured: tests/train/test_joint_depth_order.cpp, 38-50 mm off where they started 30 off). Partners:
// host/ops/loss/depth_order_loss.cpp, tests/ops/test_loss_depth_order.cpp, train/depth_order.hpp (the points and Z_o
// from the meshes), docs/losses.md.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "handsplat/raster/camera.hpp"

namespace handsplat::ops {

struct DepthOrderOptions {
  double weight = 1.0;  // λ
  double margin = 0.0;  // m, metres: how far in front of the object's surface the hand's must be
  int cell = 2;         // pixels per cell side: one visible-surface candidate per cell
  double keep = 1.0;    // share of the cells, most in order first, that the mean runs over: (0, 1]
  // false: the hand's visible surface must be m in front of the object's where `mask` is 1 (the frame
  // shows the hand there); true: m behind it (the frame shows the object where the hand's surface lies).
  bool behind = false;
};

struct DepthOrderInput {
  std::vector<float> points;      // [n, 3] hand centres, world frame (camera.world_to_camera applies)
  std::span<const uint8_t> mask;  // [H, W] 1 where the order applies: the hand's visible mask (behind: the object's)
  std::span<const float> object_depth;  // [H, W] camera-space z of the object's visible surface, +inf where none
};

struct DepthOrderResult {
  double value = 0.0;          // weighted (λ included)
  std::vector<double> points;  // dvalue/dpoints [n, 3]
  int cells = 0;               // |C|
  int kept = 0;                // |K|, 0 when C is empty
  int out_of_order = 0;        // cells of C with g > 0 (penalised when in K)
  double max_shortfall = 0.0;  // largest g over C (metres), 0 when none is positive
};

// Throws std::invalid_argument naming the field: points not a multiple of 3 or not finite (index and
// value), a mask or depth map of the wrong size, a mask value other than 0 or 1, a NaN or negative
// depth, a weight or margin not finite and >= 0, a cell < 1, a keep outside (0, 1], a camera without a positive size
// and focal lengths.
DepthOrderResult depth_order_loss(const raster::Camera& camera, const DepthOrderInput& input,
                                  const DepthOrderOptions& options = {});

}  // namespace handsplat::ops
