// A rigid object: a canonical triangle mesh, a scale and per-frame rigid poses (axis-angle +
// translation), X_cam = R(r) (s · X_canonical) + t. Partners: host/models/object_model.cpp,
// models/object_shapes.hpp (built-in meshes), io/mesh_io.hpp (files), tests/models/test_object.cpp.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <filesystem>
#include <string>

#include "handsplat/io/mesh_io.hpp"

namespace handsplat::models {

struct RigidPose {
  Eigen::Vector3d rotation = Eigen::Vector3d::Zero();     // axis-angle, radians
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();  // metres
};

// 4x4 [R s, t] mapping canonical points to the camera frame.
Eigen::Matrix4d rigid_matrix(const RigidPose& pose, double scale = 1.0);
// Axis-angle of a rotation matrix, in [0, π] (the inverse of models::rodrigues).
Eigen::Vector3d rotation_to_axis_angle(const Eigen::Matrix3d& rotation);

// Area-weighted vertex normals of a mesh, unit length (zero rows for unreferenced vertices).
io::Points3 mesh_vertex_normals(const io::TriMesh& mesh);

class ObjectModel {
 public:
  ObjectModel() = default;
  // Validates the mesh (io::validate_mesh) and the scale (finite, > 0); errors name `what`.
  explicit ObjectModel(io::TriMesh canonical, double scale = 1.0, const std::string& what = "object mesh");
  // Reads an OBJ or PLY file; errors name the file.
  static ObjectModel load(const std::filesystem::path& mesh_file, double scale = 1.0);

  const io::TriMesh& mesh() const { return mesh_; }
  double scale() const { return scale_; }
  void set_scale(double scale);  // throws unless finite and > 0
  int num_vertices() const { return mesh_.num_vertices(); }

  // [V, 3] vertices / unit normals of the posed, scaled mesh in the camera frame.
  io::Points3 posed_vertices(const RigidPose& pose) const;
  io::Points3 posed_normals(const RigidPose& pose) const;
  // Canonical-frame bounding box (before scale).
  Eigen::AlignedBox3d bounds() const;

 private:
  io::TriMesh mesh_;
  io::Points3 normals_;  // canonical, unit
  double scale_ = 1.0;
};

}  // namespace handsplat::models
