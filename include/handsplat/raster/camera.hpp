// The pinhole camera of the render contract: OpenCV axes (x right, y down, z forward), pixel (i, j)
// centred at (i + 0.5, j + 0.5). Shared by the kernels' host wrappers, the references and I/O.
#pragma once

#include <Eigen/Core>

namespace handsplat::raster {

struct Camera {
  int width = 0;
  int height = 0;
  double fx = 0, fy = 0, cx = 0, cy = 0;
  Eigen::Matrix4d world_to_camera = Eigen::Matrix4d::Identity();
  double near = 0.01;  // Gaussians with camera-space z < near are culled

  Eigen::Matrix3d rotation() const { return world_to_camera.topLeftCorner<3, 3>(); }
  Eigen::Vector3d translation() const { return world_to_camera.topRightCorner<3, 1>(); }
  // Camera centre in world coordinates, -Rᵀt (the origin of the SH view directions).
  Eigen::Vector3d centre() const { return -rotation().transpose() * translation(); }
};

}  // namespace handsplat::raster
