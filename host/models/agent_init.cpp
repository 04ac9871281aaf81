// Mesh subdivision, smoothing and the initial Gaussians of an agent (include/handsplat/models/agent_init.hpp).
// Partners: tests/models/test_agent_init.cpp; the result feeds the device agent (include/handsplat/ops/agent/).
#include "handsplat/models/agent_init.hpp"

#include <fmt/format.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <map>
#include <stdexcept>

namespace handsplat::models {
namespace {

void validate(const AttributedMesh& m) {
  const Eigen::Index V = m.vertices.rows();
  if (V == 0 || m.faces.rows() == 0)
    throw std::invalid_argument(
        fmt::format("agent mesh: {} vertices and {} faces, expected at least one of each", V, m.faces.rows()));
  if (!m.vertices.allFinite()) throw std::invalid_argument("agent mesh: vertices contain non-finite values");
  if (m.attributes.rows() != 0 && m.attributes.rows() != V)
    throw std::invalid_argument(
        fmt::format("agent mesh: attributes have {} rows, expected {} (one per vertex)", m.attributes.rows(), V));
  for (Eigen::Index f = 0; f < m.faces.rows(); ++f)
    for (int c = 0; c < 3; ++c)
      if (m.faces(f, c) < 0 || m.faces(f, c) >= V)
        throw std::invalid_argument(
            fmt::format("agent mesh: face {} has vertex id {}, expected 0..{}", f, m.faces(f, c), V - 1));
}

}  // namespace

AttributedMesh subdivide_midpoint(const AttributedMesh& m) {
  validate(m);
  const Eigen::Index V = m.vertices.rows(), F = m.faces.rows(), A = m.attributes.cols();
  std::map<std::pair<int, int>, int> mid;
  std::vector<std::pair<int, int>> edges;
  auto midpoint = [&](int a, int b) {
    const auto key = std::minmax(a, b);
    auto [it, fresh] = mid.try_emplace(key, static_cast<int>(V + edges.size()));
    if (fresh) edges.push_back(key);
    return it->second;
  };
  RowMatrixXi faces(F * 4, 3);
  for (Eigen::Index f = 0; f < F; ++f) {
    const int a = m.faces(f, 0), b = m.faces(f, 1), c = m.faces(f, 2);
    const int ab = midpoint(a, b), bc = midpoint(b, c), ca = midpoint(c, a);
    faces.row(4 * f + 0) << a, ab, ca;
    faces.row(4 * f + 1) << ab, b, bc;
    faces.row(4 * f + 2) << ca, bc, c;
    faces.row(4 * f + 3) << ab, bc, ca;
  }
  AttributedMesh out;
  const Eigen::Index V2 = V + static_cast<Eigen::Index>(edges.size());
  out.vertices.resize(V2, 3);
  out.vertices.topRows(V) = m.vertices;
  out.attributes.resize(A ? V2 : 0, A);
  if (A) out.attributes.topRows(V) = m.attributes;
  for (size_t e = 0; e < edges.size(); ++e) {
    const auto [a, b] = edges[e];
    out.vertices.row(V + e) = 0.5 * (m.vertices.row(a) + m.vertices.row(b));
    if (A) out.attributes.row(V + e) = 0.5 * (m.attributes.row(a) + m.attributes.row(b));
  }
  out.faces = std::move(faces);
  return out;
}

void smooth_laplacian(AttributedMesh& m, int iterations, double lambda) {
  if (iterations <= 0 || lambda == 0.0) return;
  validate(m);
  const Eigen::Index V = m.vertices.rows();
  std::vector<std::vector<int>> nb(V);
  for (Eigen::Index f = 0; f < m.faces.rows(); ++f)
    for (int c = 0; c < 3; ++c) {
      const int a = m.faces(f, c), b = m.faces(f, (c + 1) % 3);
      nb[a].push_back(b);
      nb[b].push_back(a);
    }
  for (auto& v : nb) {
    std::sort(v.begin(), v.end());
    v.erase(std::unique(v.begin(), v.end()), v.end());
  }
  for (int it = 0; it < iterations; ++it) {
    RowMatrix<3> next = m.vertices;
    for (Eigen::Index v = 0; v < V; ++v) {
      if (nb[v].empty()) continue;
      Eigen::RowVector3d mean = Eigen::RowVector3d::Zero();
      for (int u : nb[v]) mean += m.vertices.row(u);
      mean /= static_cast<double>(nb[v].size());
      next.row(v) += lambda * (mean - m.vertices.row(v));
    }
    m.vertices = std::move(next);
  }
}

RowMatrix<3> vertex_normals(const AttributedMesh& m) {
  validate(m);
  RowMatrix<3> n = RowMatrix<3>::Zero(m.vertices.rows(), 3);
  for (Eigen::Index f = 0; f < m.faces.rows(); ++f) {
    const Eigen::Vector3d a = m.vertices.row(m.faces(f, 0)), b = m.vertices.row(m.faces(f, 1)),
                          c = m.vertices.row(m.faces(f, 2));
    const Eigen::Vector3d fn = (b - a).cross(c - a);  // length = 2 · area: area weighting for free
    for (int k = 0; k < 3; ++k) n.row(m.faces(f, k)) += fn.transpose();
  }
  for (Eigen::Index v = 0; v < n.rows(); ++v) {
    const double len = n.row(v).norm();
    if (len > 1e-20)
      n.row(v) /= len;
    else
      n.row(v) << 0, 0, 1;
  }
  return n;
}

AgentInit init_agent(const AttributedMesh& mesh, const AgentInitOptions& o) {
  validate(mesh);
  if (o.target_count < 1)
    throw std::invalid_argument(fmt::format("AgentInitOptions.target_count is {}, expected >= 1", o.target_count));
  if (!(o.scale_factor > 0) || !(o.thin_ratio > 0))
    throw std::invalid_argument("AgentInitOptions: scale_factor and thin_ratio must be > 0");
  if (!(o.inset >= 0) || !std::isfinite(o.inset))
    throw std::invalid_argument(fmt::format("AgentInitOptions.inset is {}, expected a finite value >= 0", o.inset));
  AttributedMesh m = mesh;
  while (m.vertices.rows() < o.target_count) m = subdivide_midpoint(m);
  smooth_laplacian(m, o.smoothing_iterations, o.smoothing_lambda);
  const RowMatrix<3> normals = vertex_normals(m);
  const Eigen::Index V = m.vertices.rows();
  // Mean incident edge length per vertex.
  Eigen::VectorXd len_sum = Eigen::VectorXd::Zero(V), len_cnt = Eigen::VectorXd::Zero(V);
  for (Eigen::Index f = 0; f < m.faces.rows(); ++f)
    for (int c = 0; c < 3; ++c) {
      const int a = m.faces(f, c), b = m.faces(f, (c + 1) % 3);
      const double l = (m.vertices.row(a) - m.vertices.row(b)).norm();
      len_sum[a] += l;
      len_sum[b] += l;
      len_cnt[a] += 1;
      len_cnt[b] += 1;
    }
  double global_mean = len_cnt.sum() > 0 ? len_sum.sum() / len_cnt.sum() : 1e-3;
  if (!(global_mean > 0)) global_mean = 1e-3;

  std::vector<Eigen::Index> keep;
  const Eigen::Index n = (o.exact_count && V > o.target_count) ? o.target_count : V;
  keep.reserve(n);
  for (Eigen::Index i = 0; i < n; ++i) keep.push_back(n == V ? i : static_cast<Eigen::Index>((i * V) / n));

  AgentInit g;
  g.count = static_cast<int>(n);
  g.joints = static_cast<int>(m.attributes.cols());
  g.means.resize(n * 3);
  g.quats.resize(n * 4);
  g.scales.resize(n * 3);
  g.colors.assign(n * 3, o.grey);
  g.opacities.assign(n, o.opacity);
  g.normals.resize(n * 3);
  g.weights.resize(n * g.joints);
  g.lo = {INFINITY, INFINITY, INFINITY};
  g.hi = {-INFINITY, -INFINITY, -INFINITY};
  for (Eigen::Index i = 0; i < n; ++i) {
    const Eigen::Index v = keep[i];
    const Eigen::Vector3d nrm = normals.row(v);
    // Any tangent frame with z = n: start from the axis least aligned with n.
    Eigen::Index axis;
    nrm.cwiseAbs().minCoeff(&axis);
    const Eigen::Vector3d t1 = nrm.cross(Eigen::Vector3d::Unit(axis)).normalized(), t2 = nrm.cross(t1);
    Eigen::Matrix3d R;
    R.col(0) = t1;
    R.col(1) = t2;
    R.col(2) = nrm;
    Eigen::Quaterniond q(R);
    q.normalize();
    if (q.w() < 0) q.coeffs() = -q.coeffs();
    const double edge = len_cnt[v] > 0 ? len_sum[v] / len_cnt[v] : global_mean;
    const double s = o.scale_factor * (edge > 0 ? edge : global_mean);
    for (int c = 0; c < 3; ++c) {
      g.means[i * 3 + c] = static_cast<float>(m.vertices(v, c) - o.inset * s * nrm[c]);
      g.normals[i * 3 + c] = static_cast<float>(nrm[c]);
      g.lo[c] = std::min(g.lo[c], g.means[i * 3 + c]);
      g.hi[c] = std::max(g.hi[c], g.means[i * 3 + c]);
    }
    g.quats[i * 4 + 0] = static_cast<float>(q.w());
    g.quats[i * 4 + 1] = static_cast<float>(q.x());
    g.quats[i * 4 + 2] = static_cast<float>(q.y());
    g.quats[i * 4 + 3] = static_cast<float>(q.z());
    g.scales[i * 3 + 0] = g.scales[i * 3 + 1] = static_cast<float>(s);
    g.scales[i * 3 + 2] = static_cast<float>(s * o.thin_ratio);
    if (g.joints) {
      double sum = 0;
      for (int k = 0; k < g.joints; ++k) sum += std::max(0.0, m.attributes(v, k));
      for (int k = 0; k < g.joints; ++k)
        g.weights[i * g.joints + k] =
            static_cast<float>(sum > 0 ? std::max(0.0, m.attributes(v, k)) / sum : (k == 0 ? 1.0 : 0.0));
    }
  }
  return g;
}

AgentInit init_hand_agent(const HandModelData& model, const AgentInitOptions& options) {
  if (model.weights.rows() != model.num_vertices() || model.weights.cols() != kNumJoints)
    throw std::invalid_argument(fmt::format("hand model {}: weights are {}x{}, expected {}x{}", model.name,
                                            model.weights.rows(), model.weights.cols(), model.num_vertices(),
                                            kNumJoints));
  AttributedMesh m{model.v_template, model.faces, model.weights};
  return init_agent(m, options);
}

}  // namespace handsplat::models
