// Mesh I/O (host/io/mesh_io.cpp): OBJ and PLY (ASCII, binary LE/BE) round trips against hand-written
// files, polygon triangulation, and the error messages for every kind of broken file.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>

#include "handsplat/io/mesh_io.hpp"
#include "support/error_of.hpp"
#include "support/temp_dir.hpp"

namespace fs = std::filesystem;
using handsplat::io::TriMesh;

namespace {

using handsplat::test::error_of;

// This process's temporary folder, removed at exit.
fs::path temp_dir() {
  static const handsplat::test::TempDir d("test-mesh-io");
  return d.path();
}

void write_text(const fs::path& p, const std::string& s) {
  std::ofstream out(p, std::ios::binary);
  out << s;
}

TriMesh tetra() {
  TriMesh m;
  m.vertices.resize(4, 3);
  m.vertices << 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1;
  m.faces.resize(4, 3);
  m.faces << 0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3;
  return m;
}

}  // namespace

TEST(MeshIo, ObjQuadIsFanTriangulatedAndIndicesResolved) {
  const auto p = temp_dir() / "quad.obj";
  // Quad with slash-style indices, a negative (relative) index and comments.
  write_text(p, "# a quad\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\nf 1/1/1 2//1 3 -1 # quad\n");
  const TriMesh m = handsplat::io::read_mesh(p);
  ASSERT_EQ(m.num_vertices(), 4);
  ASSERT_EQ(m.num_faces(), 2);
  EXPECT_EQ(m.faces(0, 0), 0);
  EXPECT_EQ(m.faces(0, 1), 1);
  EXPECT_EQ(m.faces(0, 2), 2);
  EXPECT_EQ(m.faces(1, 0), 0);
  EXPECT_EQ(m.faces(1, 1), 2);
  EXPECT_EQ(m.faces(1, 2), 3);
  EXPECT_DOUBLE_EQ(m.vertices(2, 1), 1.0);
  EXPECT_FALSE(m.has_colors());
}

TEST(MeshIo, ObjRoundTripWithColours) {
  TriMesh m = tetra();
  m.vertices(3, 2) = 0.123456789;
  m.colors.resize(4, 3);
  m.colors << 1, 0, 0, 0, 1, 0, 0, 0, 1, 0.5, 0.25, 0.125;
  const auto p = temp_dir() / "tetra.obj";
  handsplat::io::write_obj(p, m);
  const TriMesh r = handsplat::io::read_obj(p);
  ASSERT_EQ(r.num_vertices(), 4);
  ASSERT_EQ(r.num_faces(), 4);
  EXPECT_TRUE((r.faces.array() == m.faces.array()).all());
  EXPECT_NEAR((r.vertices - m.vertices).cwiseAbs().maxCoeff(), 0.0, 1e-9);
  ASSERT_TRUE(r.has_colors());
  EXPECT_NEAR((r.colors - m.colors).cwiseAbs().maxCoeff(), 0.0, 1e-6);
}

TEST(MeshIo, PlyRoundTripBinaryAndAscii) {
  TriMesh m = tetra();
  m.vertices(1, 0) = 0.3;  // not exactly representable: float32 precision expected in binary
  m.colors.resize(4, 3);
  m.colors << 1, 0, 0, 0, 1, 0, 0, 0, 1, 128.0 / 255, 64.0 / 255, 32.0 / 255;
  for (auto enc : {handsplat::io::PlyEncoding::kBinaryLittleEndian, handsplat::io::PlyEncoding::kAscii}) {
    const auto p = temp_dir() / "tetra.ply";
    handsplat::io::write_ply_mesh(p, m, enc);
    const TriMesh r = handsplat::io::read_mesh(p);
    ASSERT_EQ(r.num_vertices(), 4);
    ASSERT_EQ(r.num_faces(), 4);
    EXPECT_TRUE((r.faces.array() == m.faces.array()).all());
    EXPECT_NEAR((r.vertices - m.vertices).cwiseAbs().maxCoeff(), 0.0, 1e-7);
    if (enc == handsplat::io::PlyEncoding::kBinaryLittleEndian) {
      EXPECT_EQ(r.vertices(1, 0), static_cast<double>(0.3f));
    }
    ASSERT_TRUE(r.has_colors());
    EXPECT_NEAR((r.colors - m.colors).cwiseAbs().maxCoeff(), 0.0, 1e-12);
  }
}

TEST(MeshIo, PlyHandWrittenBigEndianWithExtraElementsAndQuad) {
  // Big-endian double coordinates, an extra property, an unrelated element before 'face', and a quad.
  std::string s =
      "ply\nformat binary_big_endian 1.0\nelement vertex 4\nproperty double x\nproperty double y\n"
      "property double z\nproperty float confidence\nelement edge 1\nproperty int a\nproperty int b\n"
      "element face 1\nproperty list uchar uint vertex_index\nend_header\n";
  auto put_be = [&s](auto v) {
    char b[sizeof(v)];
    std::memcpy(b, &v, sizeof(v));
    if (std::endian::native == std::endian::little) std::reverse(b, b + sizeof(v));
    s.append(b, sizeof(v));
  };
  const double xyz[4][3] = {{0, 0, 0}, {2, 0, 0}, {2, 3, 0}, {0, 3, 0.5}};
  for (auto& v : xyz) {
    for (double c : v) put_be(c);
    put_be(0.5f);
  }
  put_be(int32_t{0});
  put_be(int32_t{1});
  put_be(uint8_t{4});
  for (uint32_t i : {0u, 1u, 2u, 3u}) put_be(i);
  const auto p = temp_dir() / "be.ply";
  write_text(p, s);
  const TriMesh m = handsplat::io::read_ply_mesh(p);
  ASSERT_EQ(m.num_vertices(), 4);
  ASSERT_EQ(m.num_faces(), 2);
  EXPECT_DOUBLE_EQ(m.vertices(2, 1), 3.0);
  EXPECT_DOUBLE_EQ(m.vertices(3, 2), 0.5);
  EXPECT_EQ(m.faces(1, 2), 3);
}

TEST(MeshIo, ErrorsNameTheFileAndTheProblem) {
  const auto d = temp_dir();
  struct Case {
    std::string name, text, expect;
  };
  const Case cases[] = {
      {"range.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n", "line 4: face index 4 out of range"},
      {"nan.obj", "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n", "vertex 1 is not finite"},
      {"word.obj", "v 0 zero 0\n", "line 1: 'zero' is not a number"},
      {"empty.obj", "# nothing\n", "mesh has 0 vertices"},
      {"nofaces.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n", "mesh has no faces"},
      {"degenerate.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 1 2\n", "face 0 repeats a vertex"},
      {"mixed.obj", "v 0 0 0 1 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "some vertices have colours"},
      {"range.ply",
       "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
       "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n",
       "face 0 references vertex 7"},
      {"short.ply",
       "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
       "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\nabc",
       "file ends inside vertex 0"},
      {"points.ply",
       "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\n"
       "end_header\n0 0 0\n",
       "no element 'face'"},
      {"nohead.ply", "ply\nformat ascii 1.0\nelement vertex 1\n", "no 'end_header'"},
      {"notply.ply", "solid stl\n", "not a PLY file"},
      {"mesh.stl", "solid\n", "unknown mesh extension '.stl'"},
  };
  for (const auto& c : cases) {
    const auto p = d / c.name;
    write_text(p, c.text);
    const std::string msg = error_of([&] { handsplat::io::read_mesh(p); });
    EXPECT_NE(msg.find(p.string()), std::string::npos) << c.name << ": " << msg;
    EXPECT_NE(msg.find(c.expect), std::string::npos) << c.name << ": got '" << msg << "' expected '" << c.expect << "'";
  }
  const std::string missing = error_of([&] { handsplat::io::read_mesh(d / "missing.obj"); });
  EXPECT_NE(missing.find("missing.obj: cannot open"), std::string::npos) << missing;
}

TEST(MeshIo, WritersRefuseInvalidMeshesAndLeaveNoFile) {
  TriMesh m = tetra();
  m.vertices(0, 0) = std::numeric_limits<double>::quiet_NaN();
  const auto p = temp_dir() / "bad_out.ply";
  fs::remove(p);
  const std::string msg = error_of([&] { handsplat::io::write_mesh(p, m); });
  EXPECT_NE(msg.find("vertex 0 is not finite"), std::string::npos) << msg;
  EXPECT_FALSE(fs::exists(p));
  TriMesh c = tetra();
  c.colors.resize(2, 3);
  c.colors.setZero();
  EXPECT_NE(error_of([&] { handsplat::io::validate_mesh(c, "colours"); }).find("2 colours for 4 vertices"),
            std::string::npos);
}
