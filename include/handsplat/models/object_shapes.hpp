// Built-in object meshes (metres, centred at the origin, closed, counter-clockwise outward faces) and a
// mesh coarsener that makes the "coarser than the truth" initial-estimate mesh. Partners:
// host/models/object_shapes.cpp, models/object_model.hpp, tests/models/test_object.cpp.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "handsplat/io/mesh_io.hpp"

namespace handsplat::models {

// Names accepted by make_builtin_object: "box", "cylinder", "bottle", "blob".
std::vector<std::string> builtin_object_names();
// The named shape at its default, hand-held size; throws listing the valid names otherwise. Colours are
// set (a per-shape base colour); the synthetic generator adds a procedural texture on top.
io::TriMesh make_builtin_object(const std::string& name);

// Rounded box of full extents `size`, edge radius `radius` (< half the smallest extent); `segments`
// grid cells per box edge before rounding.
io::TriMesh make_rounded_box(const Eigen::Vector3d& size, double radius, int segments);
// Closed cylinder along y, bevelled rim of radius `bevel`.
io::TriMesh make_cylinder(double radius, double height, double bevel, int segments, int rings);
// Surface of revolution about y through the profile (r_i, y_i), i = 0..n-1, with r_0 = r_{n-1} = 0 (poles).
io::TriMesh make_revolution(const std::vector<Eigen::Vector2d>& profile, int segments);
// Organic shape: a subdivided icosahedron of `radius`, stretched by `axes` and displaced by a few smooth
// low-frequency bumps (deterministic).
io::TriMesh make_blob(double radius, const Eigen::Vector3d& axes, int subdivisions);

// A coarse approximation: vertex clustering on a grid of `cells` cells along the largest extent, then
// `smoothing` Taubin (λ|μ) iterations, which smooth without the shrinkage of plain Laplacian steps.
// Degenerate and duplicate faces are dropped; colours are averaged per cluster.
io::TriMesh coarsen_mesh(const io::TriMesh& mesh, int cells, int smoothing);

}  // namespace handsplat::models
