// Initial Gaussians of an agent from its canonical mesh (HUGS, seed paper Section 3): midpoint
// subdivision until the vertex count reaches the target, light Laplacian smoothing, one Gaussian per
// vertex with its thin axis along the vertex normal, a scale from the local edge length, grey colour and,
// for hands, LBS weights interpolated from the model's vertex weights.
// Partners: host/models/agent_init.cpp, tests/models/test_agent_init.cpp, include/handsplat/ops/agent/.
#pragma once

#include <vector>

#include "handsplat/models/hand_model.hpp"

namespace handsplat::models {

struct AgentInitOptions {
  int target_count = 50000;        // Gaussians wanted (paper: ~50k per hand, 10k+ for the object)
  bool exact_count = true;         // keep exactly target_count vertices (evenly strided) after subdividing
  int smoothing_iterations = 1;    // umbrella-operator passes after subdivision
  double smoothing_lambda = 0.25;  // x += λ (mean of neighbours − x)
  double scale_factor = 0.5;       // in-plane standard deviation = factor · mean incident edge length
  double thin_ratio = 0.1;         // normal-axis standard deviation / in-plane one
  float grey = 0.5f;               // initial RGB
  float opacity = 0.99f;           // initial opacity (the released code fixes hands at 1)
  double inset = 0.0;              // centres moved inward along the normal by inset · in-plane σ (≥ 0)
};

// A triangle mesh with optional per-vertex attributes (e.g. LBS weights) carried through subdivision.
struct AttributedMesh {
  RowMatrix<3> vertices;   // [V, 3]
  RowMatrixXi faces;       // [F, 3] counter-clockwise seen from outside
  RowMatrixXd attributes;  // [V, A] (A may be 0), interpolated linearly at midpoints
};

// One 1-to-4 midpoint subdivision (edge midpoints shared between the two faces of an edge).
AttributedMesh subdivide_midpoint(const AttributedMesh& mesh);
// Umbrella-operator smoothing of the vertex positions (attributes untouched).
void smooth_laplacian(AttributedMesh& mesh, int iterations, double lambda);
// Area-weighted vertex normals [V, 3], unit length ((0, 0, 1) where a vertex has no area).
RowMatrix<3> vertex_normals(const AttributedMesh& mesh);

struct AgentInit {
  int count = 0;
  int joints = 0;                   // K for the weights (16 for hands, 0 for objects)
  std::vector<float> means;         // [n, 3] canonical
  std::vector<float> quats;         // [n, 4] (w, x, y, z), local z axis = the normal
  std::vector<float> scales;        // [n, 3] (s, s, thin_ratio · s)
  std::vector<float> colors;        // [n, 3]
  std::vector<float> opacities;     // [n]
  std::vector<float> normals;       // [n, 3]
  std::vector<float> weights;       // [n, joints] rows summing to 1 (empty when joints = 0)
  std::array<float, 3> lo{}, hi{};  // bounding box of the means (the triplane's box)
};

// Gaussians from a mesh; mesh.attributes, when present, become the weights (renormalised rows).
// Throws std::invalid_argument on an empty mesh, a face index out of range, a non-finite vertex or a
// target_count < 1.
AgentInit init_agent(const AttributedMesh& mesh, const AgentInitOptions& options);
// A hand agent from the model's template and skinning weights (canonical = rest pose, β = 0).
AgentInit init_hand_agent(const HandModelData& model, const AgentInitOptions& options);

}  // namespace handsplat::models
