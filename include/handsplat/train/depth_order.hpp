// The depth-order term as the joint stage applies it to one hand in one frame: the object's mesh posed
// as in the frame gives the depth of its surface, the hand's mesh the depth of the hand's visible
// surface, one point per pixel (both from the CPU z-buffer the synthetic frames come from,
// models/synth/mesh_raster.hpp), and ops::depth_order_loss compares them inside the frame's mask of
// the hand. Partners: host/train/depth_order.cpp, host/train/joint_stage.cpp,
// tests/train/test_joint_depth_order.cpp.
#pragma once

#include <Eigen/Core>
#include <array>
#include <opencv2/core.hpp>
#include <span>
#include <vector>

#include "handsplat/io/mesh_io.hpp"
#include "handsplat/ops/loss/depth_order_loss.hpp"
#include "handsplat/raster/camera.hpp"

namespace handsplat::train {

// [H, W] camera-space z of the visible surface of a mesh given in the world frame, +inf where it covers
// no pixel centre.
std::vector<float> mesh_depth(const raster::Camera& camera, const io::Points3& vertices, const io::Faces3& faces);

// The same for a mesh whose vertices are placed by A = [s R | Γ] (row-major 3x4) first.
std::vector<float> posed_mesh_depth(const raster::Camera& camera, const io::TriMesh& mesh, std::span<const double> A);

struct HandDepthOrder {
  ops::DepthOrderResult loss;    // in front, over the hand's surface points; loss.points is their gradient
  ops::DepthOrderResult behind;  // behind, where `occluded` is given (value 0 otherwise)
  Eigen::Vector3d v_transl = Eigen::Vector3d::Zero();  // dL/dΓ of both: Γ shifts the whole surface
};

// The term for a hand posed as `vertices` [V, 3] (world frame, Γ included) with `faces`, against the
// object's depth map, inside `mask` (CV_8UC1, 0/1, the camera's size). The points are too sparse if
// taken from the hand's Gaussian centres (at 512 per hand some 2-pixel cells held only centres of the
// far side, behind the object, and pushed exact hands 6 mm off), hence the mesh. Pixels on the mask's
// edge (3x3 erosion) are left out: there an anti-aliased mask and a pixel-centre z-buffer can disagree
// about which surface is in front. With `occluded` (CV_8UC1, 0/1: the object's mask less every hand's)
// and behind_options.weight > 0, the hand's surface must also lie behind the object's where the frame
// shows the object over it (behind_options.behind is set here), its edge likewise left out. The two
// orders then share one mean: each is re-weighted by its share of the kept cells of both, so every
// kept cell has one vote, λ_front or λ_behind (both values and gradients in the result carry it).
HandDepthOrder hand_depth_order(const raster::Camera& camera, const io::Points3& vertices, const io::Faces3& faces,
                                const cv::Mat& mask, std::span<const float> object_depth,
                                const ops::DepthOrderOptions& options, const cv::Mat& occluded = cv::Mat(),
                                const ops::DepthOrderOptions& behind_options = {0.0});

}  // namespace handsplat::train
