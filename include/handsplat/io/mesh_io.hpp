// Triangle meshes on disk: OBJ and PLY (ASCII, binary little- and big-endian) read by project code,
// polygons fan-triangulated, every value validated. Partners: host/io/mesh_io.cpp,
// tests/io/test_mesh_io.cpp; used by models/object_model.hpp and the sequence loader (io/sequence.hpp).
#pragma once

#include <Eigen/Core>
#include <filesystem>
#include <string>

namespace handsplat::io {

// Same layout as models::RowMatrix<3> (C order, one row per vertex), so arrays pass between layers.
using Points3 = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;
using Faces3 = Eigen::Matrix<int, Eigen::Dynamic, 3, Eigen::RowMajor>;

struct TriMesh {
  Points3 vertices;  // [V, 3] metres
  Faces3 faces;      // [F, 3] vertex ids, counter-clockwise seen from outside
  Points3 colors;    // [V, 3] RGB in [0, 1], or 0 rows when the file has none

  int num_vertices() const { return static_cast<int>(vertices.rows()); }
  int num_faces() const { return static_cast<int>(faces.rows()); }
  bool has_colors() const { return colors.rows() > 0; }
};

// Throws std::runtime_error "<what>: ..." unless the mesh has >= 3 vertices and >= 1 face, every
// coordinate is finite, every face index is in [0, V) with three distinct ids, and colours (if any)
// have one finite row per vertex.
void validate_mesh(const TriMesh& mesh, const std::string& what);

// Dispatch on the extension (.obj or .ply, case-insensitive). The result is validated; errors name
// the file (and the line for OBJ / ASCII PLY).
TriMesh read_mesh(const std::filesystem::path& path);
// OBJ: `v x y z [r g b]` and `f i j k ...` (i, i/t, i/t/n, i//n; negative = relative) are read; other
// statements (vt, vn, g, o, s, usemtl, mtllib, l, p) are ignored.
TriMesh read_obj(const std::filesystem::path& path);
// PLY 1.0: element `vertex` with x, y, z (any scalar type) and optional red, green, blue (uchar 0..255
// or float 0..1); element `face` with list `vertex_indices` (or `vertex_index`). Other elements and
// properties are skipped.
TriMesh read_ply_mesh(const std::filesystem::path& path);

enum class PlyEncoding { kAscii, kBinaryLittleEndian };

// Writers validate first and write atomically (temp file in the same folder, then rename). Coordinates
// are written with 9 significant digits (OBJ, ASCII PLY) or as float32 (binary PLY), so a round trip
// keeps float precision; colours in PLY are uchar, in OBJ floats after the coordinates.
void write_mesh(const std::filesystem::path& path, const TriMesh& mesh);  // by extension, binary PLY
void write_obj(const std::filesystem::path& path, const TriMesh& mesh);
void write_ply_mesh(const std::filesystem::path& path, const TriMesh& mesh,
                    PlyEncoding encoding = PlyEncoding::kBinaryLittleEndian);

}  // namespace handsplat::io
