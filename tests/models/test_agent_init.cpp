// Agent initialisation (host/models/agent_init.cpp): subdivision counts and shared midpoints, smoothing of
// a known configuration, normals of a cube, the Gaussian frame (thin axis along the normal), scales from
// edge lengths, exact counts, LBS weights interpolated from the procedural hand, and input errors.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>

#include "handsplat/models/agent_init.hpp"
#include "models/hand_test_util.hpp"

namespace handsplat::models {
namespace {

// Unit cube, 8 vertices, 12 outward triangles.
AttributedMesh cube() {
  AttributedMesh m;
  m.vertices.resize(8, 3);
  for (int i = 0; i < 8; ++i) m.vertices.row(i) << (i & 1), (i >> 1) & 1, (i >> 2) & 1;
  m.faces.resize(12, 3);
  m.faces << 0, 2, 1, 1, 2, 3, 4, 5, 6, 5, 7, 6, 0, 1, 4, 1, 5, 4, 2, 6, 3, 3, 6, 7, 0, 4, 2, 2, 4, 6, 1, 3, 5, 3, 7, 5;
  return m;
}

TEST(AgentInit, SubdivisionCountsAndSharedMidpoints) {
  const auto m = cube();
  const auto s = subdivide_midpoint(m);
  // V' = V + E; a closed cube triangulation has E = 18.
  EXPECT_EQ(s.vertices.rows(), 8 + 18);
  EXPECT_EQ(s.faces.rows(), 48);
  const auto s2 = subdivide_midpoint(s);
  EXPECT_EQ(s2.vertices.rows(), 26 + 72);  // E' = 2E + 3F = 36 + 36
  // The original vertices stay first and unchanged; a midpoint is the mean of its edge.
  EXPECT_TRUE(s.vertices.topRows(8).isApprox(m.vertices));
  // 12 cube-edge midpoints have one coordinate 0.5, 6 face-diagonal midpoints two.
  int edge_mids = 0, diag_mids = 0;
  for (Eigen::Index v = 8; v < s.vertices.rows(); ++v) {
    const Eigen::RowVector3d p = s.vertices.row(v);
    int halves = 0;
    for (int c = 0; c < 3; ++c) halves += std::abs(p[c] - 0.5) < 1e-12;
    edge_mids += halves == 1;
    diag_mids += halves == 2;
  }
  EXPECT_EQ(edge_mids, 12);
  EXPECT_EQ(diag_mids, 6);
}

TEST(AgentInit, NormalsOfACubeFacePointOutwards) {
  const auto s = subdivide_midpoint(cube());
  const auto n = vertex_normals(s);
  for (Eigen::Index v = 0; v < s.vertices.rows(); ++v) {
    const Eigen::Vector3d dir = (s.vertices.row(v).transpose() - Eigen::Vector3d(0.5, 0.5, 0.5));
    EXPECT_GT(n.row(v).dot(dir), 0.0) << "vertex " << v;
    EXPECT_NEAR(n.row(v).norm(), 1.0, 1e-12);
  }
  // The centre of the face z = 1 (a face-diagonal midpoint) has normal +z.
  for (Eigen::Index v = 8; v < s.vertices.rows(); ++v)
    if ((s.vertices.row(v) - Eigen::RowVector3d(0.5, 0.5, 1.0)).norm() < 1e-12) {
      EXPECT_LT((n.row(v) - Eigen::RowVector3d(0, 0, 1)).norm(), 1e-12);
    }
}

TEST(AgentInit, SmoothingMovesTowardsTheNeighbourMean) {
  AttributedMesh m;
  m.vertices.resize(4, 3);
  m.vertices << 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1;
  m.faces.resize(4, 3);
  m.faces << 0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3;
  smooth_laplacian(m, 1, 0.5);
  // Vertex 0's neighbours 1, 2, 3 have mean (1/3, 1/3, 1/3): halfway there.
  EXPECT_TRUE(m.vertices.row(0).isApprox(Eigen::RowVector3d(1, 1, 1) / 6.0));
}

TEST(AgentInit, GaussiansAlignedToNormalsWithEdgeScales) {
  AgentInitOptions o;
  o.target_count = 90;
  o.smoothing_iterations = 0;
  const auto g = init_agent(cube(), o);
  EXPECT_EQ(g.count, 90);  // 98 after two levels, trimmed to 90
  ASSERT_EQ(g.means.size(), 270u);
  EXPECT_EQ(g.joints, 0);
  for (int i = 0; i < g.count; ++i) {
    const Eigen::Quaterniond q(g.quats[i * 4], g.quats[i * 4 + 1], g.quats[i * 4 + 2], g.quats[i * 4 + 3]);
    const Eigen::Vector3d z = q.toRotationMatrix().col(2);
    const Eigen::Vector3d n(g.normals[i * 3], g.normals[i * 3 + 1], g.normals[i * 3 + 2]);
    EXPECT_LT((z - n).norm(), 1e-5) << "Gaussian " << i << ": its thin axis is not the normal";
    EXPECT_NEAR(g.scales[i * 3 + 2], o.thin_ratio * g.scales[i * 3], 1e-7);
    // Two levels on a unit cube: edges of 0.25 and diagonals of 0.354, so 0.5 · mean in [0.125, 0.177].
    EXPECT_GE(g.scales[i * 3], 0.125f - 1e-6f);
    EXPECT_LE(g.scales[i * 3], 0.177f);
    EXPECT_EQ(g.colors[i * 3], o.grey);
  }
  EXPECT_EQ(g.lo[0], 0.f);
  EXPECT_EQ(g.hi[2], 1.f);
}

// The inset moves every centre by inset · (its in-plane σ) against its normal and changes nothing else.
TEST(AgentInit, InsetMovesEveryCentreInwardByItsScale) {
  AgentInitOptions o;
  o.target_count = 90;
  o.smoothing_iterations = 0;
  const auto on = init_agent(cube(), o);
  o.inset = 0.75;
  const auto in = init_agent(cube(), o);
  ASSERT_EQ(in.count, on.count);
  for (int i = 0; i < in.count; ++i)
    for (int c = 0; c < 3; ++c)
      EXPECT_NEAR(in.means[i * 3 + c], on.means[i * 3 + c] - 0.75f * on.scales[i * 3] * on.normals[i * 3 + c], 1e-6f)
          << "Gaussian " << i;
  EXPECT_EQ(in.scales, on.scales);
  EXPECT_EQ(in.quats, on.quats);
  // Inside a unit cube: every centre moved towards its centre.
  for (int i = 0; i < in.count; ++i) {
    const Eigen::Vector3f c(0.5f, 0.5f, 0.5f);
    EXPECT_LT((Eigen::Vector3f(in.means[i * 3], in.means[i * 3 + 1], in.means[i * 3 + 2]) - c).norm(),
              (Eigen::Vector3f(on.means[i * 3], on.means[i * 3 + 1], on.means[i * 3 + 2]) - c).norm());
  }
  o.inset = -0.1;
  EXPECT_THROW(init_agent(cube(), o), std::invalid_argument);
  o.inset = NAN;
  EXPECT_THROW(init_agent(cube(), o), std::invalid_argument);
}

TEST(AgentInit, HandWeightsInterpolatedFromTheModel) {
  const auto hand = test::procedural_hand(true);
  const auto& d = hand.data();
  AgentInitOptions o;
  o.target_count = 4 * d.num_vertices();
  o.exact_count = false;
  const auto g = init_hand_agent(d, o);
  EXPECT_GE(g.count, o.target_count);
  ASSERT_EQ(g.joints, 16);
  // Original vertices keep the model's weights; every row sums to 1.
  for (int v = 0; v < d.num_vertices(); ++v)
    for (int k = 0; k < 16; ++k) ASSERT_NEAR(g.weights[v * 16 + k], d.weights(v, k), 1e-6);
  for (int i = 0; i < g.count; ++i) {
    double s = 0;
    for (int k = 0; k < 16; ++k) s += g.weights[i * 16 + k];
    ASSERT_NEAR(s, 1.0, 1e-5) << "Gaussian " << i;
  }
  // One subdivision level: vertex V + e is the midpoint of an edge, weights the mean of its ends.
  const auto s1 = subdivide_midpoint({d.v_template, d.faces, d.weights});
  const int V = d.num_vertices(), v = V + 3;
  int found = 0;
  for (int a = 0; a < V && !found; ++a)
    for (int b = a + 1; b < V && !found; ++b)
      if ((0.5 * (d.v_template.row(a) + d.v_template.row(b)) - s1.vertices.row(v)).norm() < 1e-12) {
        found = 1;
        for (int k = 0; k < 16; ++k) EXPECT_NEAR(s1.attributes(v, k), 0.5 * (d.weights(a, k) + d.weights(b, k)), 1e-12);
      }
  EXPECT_EQ(found, 1) << "midpoint " << v << " matches no edge";
}

TEST(AgentInit, RejectsBadInput) {
  AgentInitOptions o;
  AttributedMesh empty;
  EXPECT_THROW(init_agent(empty, o), std::invalid_argument);
  auto m = cube();
  m.faces(3, 1) = 8;
  try {
    init_agent(m, o);
    FAIL() << "expected a throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("face 3 has vertex id 8, expected 0..7"), std::string::npos) << e.what();
  }
  m = cube();
  m.vertices(2, 0) = NAN;
  EXPECT_THROW(init_agent(m, o), std::invalid_argument);
  o.target_count = 0;
  EXPECT_THROW(init_agent(cube(), o), std::invalid_argument);
}

}  // namespace
}  // namespace handsplat::models
