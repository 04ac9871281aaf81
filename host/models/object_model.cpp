// Rigid object model (include/handsplat/models/object_model.hpp): validation, posing and normals.
// Tested by tests/models/test_object.cpp.
#include "handsplat/models/object_model.hpp"

#include <fmt/format.h>

#include <cmath>
#include <stdexcept>

namespace handsplat::models {

namespace {
Eigen::Matrix3d rotation_of(const Eigen::Vector3d& r) {
  const double angle = r.norm();
  if (angle < 1e-300) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(angle, r / angle).toRotationMatrix();
}
}  // namespace

Eigen::Matrix4d rigid_matrix(const RigidPose& pose, double scale) {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() = rotation_of(pose.rotation) * scale;
  m.topRightCorner<3, 1>() = pose.translation;
  return m;
}

Eigen::Vector3d rotation_to_axis_angle(const Eigen::Matrix3d& rotation) {
  const Eigen::AngleAxisd aa(rotation);
  return aa.axis() * aa.angle();
}

io::Points3 mesh_vertex_normals(const io::TriMesh& mesh) {
  io::Points3 n = io::Points3::Zero(mesh.vertices.rows(), 3);
  for (Eigen::Index f = 0; f < mesh.faces.rows(); ++f) {
    const Eigen::Vector3d a = mesh.vertices.row(mesh.faces(f, 0));
    const Eigen::Vector3d b = mesh.vertices.row(mesh.faces(f, 1));
    const Eigen::Vector3d c = mesh.vertices.row(mesh.faces(f, 2));
    const Eigen::Vector3d fn = (b - a).cross(c - a);  // length = 2 area: area weighting for free
    for (int k = 0; k < 3; ++k) n.row(mesh.faces(f, k)) += fn.transpose();
  }
  for (Eigen::Index i = 0; i < n.rows(); ++i) {
    const double len = n.row(i).norm();
    if (len > 0) n.row(i) /= len;
  }
  return n;
}

ObjectModel::ObjectModel(io::TriMesh canonical, double scale, const std::string& what) : mesh_(std::move(canonical)) {
  io::validate_mesh(mesh_, what);
  if (!std::isfinite(scale) || scale <= 0)
    throw std::runtime_error(fmt::format("{}: scale is {}, expected a positive number", what, scale));
  scale_ = scale;
  normals_ = mesh_vertex_normals(mesh_);
}

ObjectModel ObjectModel::load(const std::filesystem::path& mesh_file, double scale) {
  return ObjectModel(io::read_mesh(mesh_file), scale, mesh_file.string());
}

void ObjectModel::set_scale(double scale) {
  if (!std::isfinite(scale) || scale <= 0)
    throw std::runtime_error(fmt::format("object scale is {}, expected a positive number", scale));
  scale_ = scale;
}

io::Points3 ObjectModel::posed_vertices(const RigidPose& pose) const {
  const Eigen::Matrix3d R = rotation_of(pose.rotation);
  io::Points3 out = (scale_ * mesh_.vertices) * R.transpose();
  out.rowwise() += pose.translation.transpose();
  return out;
}

io::Points3 ObjectModel::posed_normals(const RigidPose& pose) const {
  return normals_ * rotation_of(pose.rotation).transpose();
}

Eigen::AlignedBox3d ObjectModel::bounds() const {
  Eigen::AlignedBox3d box;
  for (Eigen::Index i = 0; i < mesh_.vertices.rows(); ++i) box.extend(mesh_.vertices.row(i).transpose());
  return box;
}

}  // namespace handsplat::models
