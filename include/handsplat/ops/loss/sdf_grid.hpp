// Signed distance of a closed triangle mesh, tabulated on a regular grid in double on the host, for the
// joint stage's penetration term (ops/loss/penetration_loss.hpp). Nodes hold the exact distance to the
// nearest triangle (an AABB tree over the faces, searched from the neighbours' nearest faces); the sign is the winding
// number counted along rays of the grid lines (signed crossings, tie-broken so a ray through a shared edge or vertex
// counts once), a majority over the x, y and z rays, so one pierced spot does not flip a whole line. It takes plain
// Eigen arrays (io::TriMesh's vertices and faces have this layout), so ops need not see io. Partners:
// host/ops/loss/sdf_grid.cpp, tests/ops/test_loss_penetration.cpp, docs/losses.md.
#pragma once

#include <Eigen/Core>
#include <array>
#include <vector>

namespace handsplat::ops {

using SdfVertices = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;  // [V, 3]
using SdfFaces = Eigen::Matrix<int, Eigen::Dynamic, 3, Eigen::RowMajor>;        // [F, 3]

struct SdfGridOptions {
  int cells = 64;        // cells along the grid's longest side, margin included (2..1024)
  int margin_cells = 2;  // empty cells between the mesh's bounding box and the grid's border (>= 1)
};

struct SdfSample {
  double distance = 0.0;                               // negative inside
  Eigen::Vector3d gradient = Eigen::Vector3d::Zero();  // d distance / dx of the interpolant
};

class SdfGrid {
 public:
  SdfGrid() = default;
  // Throws std::invalid_argument naming the problem: fewer than 1 face, a non-finite coordinate, a face
  // index out of range, a degenerate bounding box, options out of range.
  SdfGrid(const SdfVertices& vertices, const SdfFaces& faces, const SdfGridOptions& options = {});

  // Trilinear interpolation of the node values and its analytic gradient (one-sided at cell faces: the
  // cell containing x, the upper one on a tie). Outside the grid: the distance from x to the grid's box
  // plus the sample at the nearest point of the box (the border nodes lie outside the mesh, so far
  // points are outside), with that function's gradient.
  SdfSample sample(const Eigen::Vector3d& x) const;

  bool empty() const { return values_.empty(); }
  double spacing() const { return h_; }
  const Eigen::Vector3d& origin() const { return origin_; }   // node (0, 0, 0)
  const std::array<int, 3>& nodes() const { return nodes_; }  // per axis, cells + 1
  Eigen::Vector3d node_position(int i, int j, int k) const { return origin_ + h_ * Eigen::Vector3d(i, j, k); }
  double node(int i, int j, int k) const { return values_[index(i, j, k)]; }

 private:
  size_t index(int i, int j, int k) const { return (static_cast<size_t>(k) * nodes_[1] + j) * nodes_[0] + i; }

  Eigen::Vector3d origin_ = Eigen::Vector3d::Zero();
  double h_ = 0.0;
  std::array<int, 3> nodes_{0, 0, 0};
  std::vector<double> values_;  // [nz, ny, nx]
};

// Exact distance from p to the triangle (a, b, c) (Ericson, Real-Time Collision Detection, 5.1.5), and
// the closest point when `closest` is given.
double point_triangle_distance(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                               const Eigen::Vector3d& c, Eigen::Vector3d* closest = nullptr);

}  // namespace handsplat::ops
