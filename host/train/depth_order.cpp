// posed_mesh_depth, hand_depth_order (include/handsplat/train/depth_order.hpp).
#include "handsplat/train/depth_order.hpp"

#include <fmt/format.h>

#include <cmath>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <utility>

#include "handsplat/models/synth/mesh_raster.hpp"

namespace handsplat::train {

std::vector<float> mesh_depth(const raster::Camera& camera, const io::Points3& vertices, const io::Faces3& faces) {
  models::synth::RasterMesh m;
  m.vertices = vertices;
  m.faces = faces;
  return models::synth::render_meshes(camera, {m}).depth;
}

std::vector<float> posed_mesh_depth(const raster::Camera& camera, const io::TriMesh& mesh, std::span<const double> A) {
  if (A.size() != 12)
    throw std::invalid_argument(fmt::format("posed_mesh_depth: A has {} values, expected 12", A.size()));
  io::Points3 placed(mesh.vertices.rows(), 3);
  for (Eigen::Index v = 0; v < mesh.vertices.rows(); ++v)
    for (int r = 0; r < 3; ++r)
      placed(v, r) = A[4 * r + 3] + A[4 * r] * mesh.vertices(v, 0) + A[4 * r + 1] * mesh.vertices(v, 1) +
                     A[4 * r + 2] * mesh.vertices(v, 2);
  return mesh_depth(camera, placed, mesh.faces);
}

namespace {

void check_mask(const char* name, const raster::Camera& camera, const cv::Mat& mask) {
  if (mask.type() != CV_8UC1 || mask.cols != camera.width || mask.rows != camera.height || !mask.isContinuous())
    throw std::invalid_argument(
        fmt::format("hand_depth_order: {} is {}x{} of type {}, expected a continuous {}x{} "
                    "CV_8UC1",
                    name, mask.cols, mask.rows, mask.type(), camera.width, camera.height));
}

// The order inside `mask` (eroded by 3x3) between the hand's visible surface `surface` (its z-buffer) and
// the object's, one point per pixel.
ops::DepthOrderResult order_inside(const raster::Camera& camera, const std::vector<float>& surface, const cv::Mat& mask,
                                   std::span<const float> object_depth, const ops::DepthOrderOptions& options) {
  cv::Mat interior;
  cv::erode(mask, interior, cv::Mat::ones(3, 3, CV_8U), cv::Point(-1, -1), 1, cv::BORDER_CONSTANT, cv::Scalar(0));
  const Eigen::Matrix3d Rt = camera.rotation().transpose();
  const Eigen::Vector3d tc = camera.translation();
  ops::DepthOrderInput in;
  for (int y = 0; y < camera.height; ++y)
    for (int x = 0; x < camera.width; ++x) {
      const size_t p = static_cast<size_t>(y) * camera.width + x;
      const double z = surface[p];
      // Pixels the loss would skip anyway are not turned into points.
      if (!interior.at<uint8_t>(y, x) || !std::isfinite(z) || p >= object_depth.size() ||
          !std::isfinite(object_depth[p]))
        continue;
      // The surface point seen at the pixel's centre, which projects back into that pixel.
      const Eigen::Vector3d cam(z * (x + 0.5 - camera.cx) / camera.fx, z * (y + 0.5 - camera.cy) / camera.fy, z);
      const Eigen::Vector3d world = Rt * (cam - tc);
      for (int c = 0; c < 3; ++c) in.points.push_back(static_cast<float>(world[c]));
    }
  in.mask = std::span<const uint8_t>(interior.ptr<uint8_t>(), interior.total());
  in.object_depth = object_depth;
  ops::DepthOrderOptions o = options;
  o.cell = 1;  // one point per pixel already
  return ops::depth_order_loss(camera, in, o);
}

}  // namespace

HandDepthOrder hand_depth_order(const raster::Camera& camera, const io::Points3& vertices, const io::Faces3& faces,
                                const cv::Mat& mask, std::span<const float> object_depth,
                                const ops::DepthOrderOptions& options, const cv::Mat& occluded,
                                const ops::DepthOrderOptions& behind_options) {
  check_mask("mask", camera, mask);
  const bool behind = behind_options.weight > 0 && !occluded.empty();
  if (behind) check_mask("occluded", camera, occluded);
  const auto surface = mesh_depth(camera, vertices, faces);
  HandDepthOrder r;
  ops::DepthOrderOptions front = options;
  front.behind = false;
  r.loss = order_inside(camera, surface, mask, object_depth, front);
  if (behind) {
    ops::DepthOrderOptions back = behind_options;
    back.behind = true;
    r.behind = order_inside(camera, surface, occluded, object_depth, back);
    // One vote per kept cell of either order: each mean is re-weighted by its share of the kept cells,
    // so a few cells where the frame shows the object over a hand that is mostly in front (a
    // misplaced finger, a fingertip that curls round the object's far side) do not weigh as much as the
    // whole hand's front.
    // A front order of weight 0 is off and has no vote.
    const double front_kept = options.weight > 0 ? r.loss.kept : 0.0, kept = front_kept + r.behind.kept;
    for (auto [part, own] : {std::pair{&r.loss, front_kept}, {&r.behind, static_cast<double>(r.behind.kept)}}) {
      const double share = kept > 0 ? own / kept : 0.0;
      part->value *= share;
      for (double& g : part->points) g *= share;
    }
    for (size_t k = 0; k < r.behind.points.size(); ++k) r.v_transl[static_cast<int>(k % 3)] += r.behind.points[k];
  }
  for (size_t k = 0; k < r.loss.points.size(); ++k) r.v_transl[static_cast<int>(k % 3)] += r.loss.points[k];
  return r;
}

}  // namespace handsplat::train
