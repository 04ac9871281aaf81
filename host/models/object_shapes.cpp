// Built-in object meshes and the vertex-clustering coarsener (include/handsplat/models/object_shapes.hpp).
// Every generator ends by orienting faces outward (positive signed volume), so callers can rely on
// counter-clockwise-from-outside winding. Tested by tests/models/test_object.cpp.
#include "handsplat/models/object_shapes.hpp"

#include <fmt/format.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <numbers>
#include <set>
#include <stdexcept>
#include <tuple>
#include <unordered_map>

namespace handsplat::models {

namespace {

struct Builder {
  std::vector<Eigen::Vector3d> v;
  std::vector<Eigen::Vector3i> f;
  int add(const Eigen::Vector3d& p) {
    v.push_back(p);
    return static_cast<int>(v.size()) - 1;
  }
  void tri(int a, int b, int c) { f.emplace_back(a, b, c); }
  io::TriMesh mesh() const {
    io::TriMesh m;
    m.vertices.resize(static_cast<Eigen::Index>(v.size()), 3);
    for (size_t i = 0; i < v.size(); ++i) m.vertices.row(static_cast<Eigen::Index>(i)) = v[i].transpose();
    m.faces.resize(static_cast<Eigen::Index>(f.size()), 3);
    for (size_t i = 0; i < f.size(); ++i) m.faces.row(static_cast<Eigen::Index>(i)) = f[i].transpose();
    return m;
  }
};

double signed_volume(const io::TriMesh& m) {
  double vol = 0;
  for (Eigen::Index f = 0; f < m.faces.rows(); ++f) {
    const Eigen::Vector3d a = m.vertices.row(m.faces(f, 0));
    const Eigen::Vector3d b = m.vertices.row(m.faces(f, 1));
    const Eigen::Vector3d c = m.vertices.row(m.faces(f, 2));
    vol += a.dot(b.cross(c)) / 6.0;
  }
  return vol;
}

void orient_outward(io::TriMesh& m) {
  if (signed_volume(m) < 0) m.faces.col(1).swap(m.faces.col(2));
}

// Merges vertices closer than `eps` (grid hashing), dropping faces that collapse.
io::TriMesh weld(const io::TriMesh& in, double eps) {
  std::map<std::tuple<long long, long long, long long>, int> ids;
  std::vector<int> remap(static_cast<size_t>(in.vertices.rows()));
  Builder b;
  for (Eigen::Index i = 0; i < in.vertices.rows(); ++i) {
    const auto key = std::make_tuple(std::llround(in.vertices(i, 0) / eps), std::llround(in.vertices(i, 1) / eps),
                                     std::llround(in.vertices(i, 2) / eps));
    auto it = ids.find(key);
    if (it == ids.end()) it = ids.emplace(key, b.add(in.vertices.row(i).transpose())).first;
    remap[static_cast<size_t>(i)] = it->second;
  }
  for (Eigen::Index f = 0; f < in.faces.rows(); ++f) {
    const int a = remap[static_cast<size_t>(in.faces(f, 0))], c1 = remap[static_cast<size_t>(in.faces(f, 1))],
              c2 = remap[static_cast<size_t>(in.faces(f, 2))];
    if (a != c1 && c1 != c2 && a != c2) b.tri(a, c1, c2);
  }
  return b.mesh();
}

void set_color(io::TriMesh& m, const Eigen::Vector3d& rgb) {
  m.colors.resize(m.vertices.rows(), 3);
  m.colors.rowwise() = rgb.transpose();
}

// Chaikin corner cutting keeps both end points (the poles) and rounds every interior corner.
std::vector<Eigen::Vector2d> chaikin(std::vector<Eigen::Vector2d> p, int iterations) {
  for (int it = 0; it < iterations; ++it) {
    std::vector<Eigen::Vector2d> q;
    q.push_back(p.front());
    for (size_t i = 0; i + 1 < p.size(); ++i) {
      if (i > 0) q.push_back(0.75 * p[i] + 0.25 * p[i + 1]);
      if (i + 2 < p.size()) q.push_back(0.25 * p[i] + 0.75 * p[i + 1]);
    }
    q.push_back(p.back());
    p = std::move(q);
  }
  return p;
}

// Uniform arc-length resampling to `n` points (ends kept).
std::vector<Eigen::Vector2d> resample(const std::vector<Eigen::Vector2d>& p, int n) {
  std::vector<double> s(p.size(), 0.0);
  for (size_t i = 1; i < p.size(); ++i) s[i] = s[i - 1] + (p[i] - p[i - 1]).norm();
  std::vector<Eigen::Vector2d> out;
  size_t seg = 0;
  for (int k = 0; k < n; ++k) {
    const double target = s.back() * k / (n - 1);
    while (seg + 2 < p.size() && s[seg + 1] < target) ++seg;
    const double len = s[seg + 1] - s[seg];
    const double a = len > 0 ? std::clamp((target - s[seg]) / len, 0.0, 1.0) : 0.0;
    out.push_back((1 - a) * p[seg] + a * p[seg + 1]);
  }
  out.front() = p.front();
  out.back() = p.back();
  return out;
}

}  // namespace

std::vector<std::string> builtin_object_names() { return {"box", "cylinder", "bottle", "blob"}; }

io::TriMesh make_builtin_object(const std::string& name) {
  io::TriMesh m;
  if (name == "box") {
    m = make_rounded_box({0.16, 0.10, 0.09}, 0.008, 24);
    set_color(m, {0.78, 0.52, 0.28});
  } else if (name == "cylinder") {
    m = make_cylinder(0.04, 0.19, 0.006, 48, 64);
    set_color(m, {0.20, 0.42, 0.80});
  } else if (name == "bottle") {
    const std::vector<Eigen::Vector2d> ctrl = {{0.0, -0.11},   {0.032, -0.11}, {0.040, -0.108}, {0.042, -0.095},
                                               {0.042, 0.015}, {0.039, 0.04},  {0.024, 0.068},  {0.016, 0.082},
                                               {0.016, 0.102}, {0.019, 0.104}, {0.019, 0.118},  {0.0, 0.118}};
    m = make_revolution(resample(chaikin(ctrl, 3), 90), 48);
    set_color(m, {0.25, 0.62, 0.35});
  } else if (name == "blob") {
    m = make_blob(0.055, {1.3, 0.9, 1.0}, 4);
    set_color(m, {0.86, 0.72, 0.30});
  } else {
    std::string names;
    for (const auto& n : builtin_object_names()) names += (names.empty() ? "" : ", ") + n;
    throw std::runtime_error(fmt::format("unknown object '{}', expected one of {} (or pass a mesh file)", name, names));
  }
  return m;
}

io::TriMesh make_rounded_box(const Eigen::Vector3d& size, double radius, int segments) {
  const Eigen::Vector3d h = size / 2;
  if (!(radius >= 0) || radius >= h.minCoeff())
    throw std::runtime_error(fmt::format("rounded box: radius {} must be in [0, {})", radius, h.minCoeff()));
  Builder b;
  const double longest = size.maxCoeff();
  for (int axis = 0; axis < 3; ++axis) {
    for (int sign : {-1, 1}) {
      int u = (axis + 1) % 3, v = (axis + 2) % 3;  // e_u × e_v = e_axis
      if (sign < 0) std::swap(u, v);
      const int nu = std::max(2, static_cast<int>(std::lround(segments * size[u] / longest)));
      const int nv = std::max(2, static_cast<int>(std::lround(segments * size[v] / longest)));
      const int base = static_cast<int>(b.v.size());
      for (int j = 0; j <= nv; ++j) {
        for (int i = 0; i <= nu; ++i) {
          Eigen::Vector3d p;
          p[axis] = sign * h[axis];
          p[u] = -h[u] + size[u] * i / nu;
          p[v] = -h[v] + size[v] * j / nv;
          b.add(p);
        }
      }
      for (int j = 0; j < nv; ++j) {
        for (int i = 0; i < nu; ++i) {
          const int a = base + j * (nu + 1) + i;
          b.tri(a, a + 1, a + nu + 2);
          b.tri(a, a + nu + 2, a + nu + 1);
        }
      }
    }
  }
  io::TriMesh m = weld(b.mesh(), 1e-9);
  const Eigen::Vector3d inner = h.array() - radius;
  for (Eigen::Index i = 0; i < m.vertices.rows(); ++i) {
    const Eigen::Vector3d p = m.vertices.row(i);
    const Eigen::Vector3d c = p.cwiseMax(-inner).cwiseMin(inner);
    const Eigen::Vector3d d = p - c;
    if (d.norm() > 0) m.vertices.row(i) = (c + radius * d.normalized()).transpose();
  }
  orient_outward(m);
  return m;
}

io::TriMesh make_cylinder(double radius, double height, double bevel, int segments, int rings) {
  const double y = height / 2;
  const double b = std::clamp(bevel, 1e-6, std::min(radius, y) * 0.5);
  const std::vector<Eigen::Vector2d> ctrl = {{0, -y},         {radius - b, -y}, {radius, -y},    {radius, -y + b},
                                             {radius, y - b}, {radius, y},      {radius - b, y}, {0, y}};
  return make_revolution(resample(chaikin(ctrl, 3), rings), segments);
}

io::TriMesh make_revolution(const std::vector<Eigen::Vector2d>& profile, int segments) {
  if (profile.size() < 3 || segments < 3)
    throw std::runtime_error("surface of revolution: expected >= 3 profile points and >= 3 segments");
  Builder b;
  const int bottom = b.add({0, profile.front().y(), 0});
  std::vector<int> ring_start;
  for (size_t i = 1; i + 1 < profile.size(); ++i) {
    ring_start.push_back(static_cast<int>(b.v.size()));
    for (int s = 0; s < segments; ++s) {
      const double phi = 2 * std::numbers::pi * s / segments;
      b.add({profile[i].x() * std::cos(phi), profile[i].y(), profile[i].x() * std::sin(phi)});
    }
  }
  const int top = b.add({0, profile.back().y(), 0});
  const int nr = static_cast<int>(ring_start.size());
  for (int s = 0; s < segments; ++s) {
    const int s1 = (s + 1) % segments;
    b.tri(bottom, ring_start[0] + s, ring_start[0] + s1);
    for (int r = 0; r + 1 < nr; ++r) {
      const int a = ring_start[static_cast<size_t>(r)], c = ring_start[static_cast<size_t>(r) + 1];
      b.tri(a + s, c + s, c + s1);
      b.tri(a + s, c + s1, a + s1);
    }
    b.tri(top, ring_start[static_cast<size_t>(nr) - 1] + s1, ring_start[static_cast<size_t>(nr) - 1] + s);
  }
  io::TriMesh m = b.mesh();
  orient_outward(m);
  return m;
}

io::TriMesh make_blob(double radius, const Eigen::Vector3d& axes, int subdivisions) {
  // Icosahedron, then 4:1 subdivision with midpoints pushed to the sphere.
  const double t = (1 + std::sqrt(5.0)) / 2;
  std::vector<Eigen::Vector3d> v = {{-1, t, 0},  {1, t, 0},  {-1, -t, 0}, {1, -t, 0}, {0, -1, t},  {0, 1, t},
                                    {0, -1, -t}, {0, 1, -t}, {t, 0, -1},  {t, 0, 1},  {-t, 0, -1}, {-t, 0, 1}};
  for (auto& p : v) p.normalize();
  std::vector<Eigen::Vector3i> f = {{0, 11, 5},  {0, 5, 1},  {0, 1, 7},  {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
                                    {11, 10, 2}, {10, 7, 6}, {7, 1, 8},  {3, 9, 4},  {3, 4, 2},   {3, 2, 6}, {3, 6, 8},
                                    {3, 8, 9},   {4, 9, 5},  {2, 4, 11}, {6, 2, 10}, {8, 6, 7},   {9, 8, 1}};
  for (int s = 0; s < subdivisions; ++s) {
    std::map<std::pair<int, int>, int> mid;
    auto midpoint = [&](int a, int b) {
      const auto key = std::minmax(a, b);
      auto it = mid.find(key);
      if (it != mid.end()) return it->second;
      v.push_back((v[static_cast<size_t>(a)] + v[static_cast<size_t>(b)]).normalized());
      const int id = static_cast<int>(v.size()) - 1;
      mid.emplace(key, id);
      return id;
    };
    std::vector<Eigen::Vector3i> nf;
    for (const auto& tri : f) {
      const int a = midpoint(tri[0], tri[1]), b = midpoint(tri[1], tri[2]), c = midpoint(tri[2], tri[0]);
      nf.emplace_back(tri[0], a, c);
      nf.emplace_back(tri[1], b, a);
      nf.emplace_back(tri[2], c, b);
      nf.emplace_back(a, b, c);
    }
    f = std::move(nf);
  }
  // Smooth bumps: a few fixed low-frequency waves over the direction (an organic, gourd-like form).
  const std::array<Eigen::Vector4d, 4> waves = {
      Eigen::Vector4d(2.1, 0.4, 0.0, 0.10), Eigen::Vector4d(-0.6, 1.8, 0.9, 0.07),
      Eigen::Vector4d(0.3, -0.9, 2.3, 0.05), Eigen::Vector4d(1.2, 1.1, -1.4, 0.04)};
  Builder b;
  for (const auto& d : v) {
    double r = 1.0;
    for (size_t k = 0; k < waves.size(); ++k) r += waves[k][3] * std::sin(waves[k].head<3>().dot(d) + 0.7 * k);
    r += 0.12 * d.x() * d.x() * (d.x() > 0 ? 1.0 : -0.6);  // one end wider: a pear-like asymmetry
    b.add(radius * r * d.cwiseProduct(axes));
  }
  b.f = f;
  io::TriMesh m = b.mesh();
  m.vertices.rowwise() -= m.vertices.colwise().mean();
  orient_outward(m);
  return m;
}

io::TriMesh coarsen_mesh(const io::TriMesh& mesh, int cells, int smoothing) {
  io::validate_mesh(mesh, "coarsen_mesh input");
  if (cells < 2) throw std::runtime_error(fmt::format("coarsen_mesh: cells is {}, expected >= 2", cells));
  const Eigen::Vector3d lo = mesh.vertices.colwise().minCoeff();
  const Eigen::Vector3d hi = mesh.vertices.colwise().maxCoeff();
  const double cell = std::max((hi - lo).maxCoeff() / cells, 1e-12);
  std::map<std::array<long long, 3>, int> cluster_of;
  std::vector<Eigen::Vector3d> sum, csum;
  std::vector<int> count;
  std::vector<int> remap(static_cast<size_t>(mesh.vertices.rows()));
  for (Eigen::Index i = 0; i < mesh.vertices.rows(); ++i) {
    const Eigen::Vector3d q = (mesh.vertices.row(i).transpose() - lo) / cell;
    const std::array<long long, 3> key = {static_cast<long long>(std::floor(q.x())),
                                          static_cast<long long>(std::floor(q.y())),
                                          static_cast<long long>(std::floor(q.z()))};
    auto it = cluster_of.find(key);
    if (it == cluster_of.end()) {
      it = cluster_of.emplace(key, static_cast<int>(sum.size())).first;
      sum.emplace_back(Eigen::Vector3d::Zero());
      csum.emplace_back(Eigen::Vector3d::Zero());
      count.push_back(0);
    }
    const auto c = static_cast<size_t>(it->second);
    sum[c] += mesh.vertices.row(i).transpose();
    if (mesh.has_colors()) csum[c] += mesh.colors.row(i).transpose();
    ++count[c];
    remap[static_cast<size_t>(i)] = it->second;
  }
  // Faces between three different clusters survive; duplicates (same vertex set) are kept once.
  std::set<std::array<int, 3>> seen;
  std::vector<Eigen::Vector3i> faces;
  for (Eigen::Index f = 0; f < mesh.faces.rows(); ++f) {
    const int a = remap[static_cast<size_t>(mesh.faces(f, 0))], b = remap[static_cast<size_t>(mesh.faces(f, 1))],
              c = remap[static_cast<size_t>(mesh.faces(f, 2))];
    if (a == b || b == c || a == c) continue;
    std::array<int, 3> key = {a, b, c};
    std::sort(key.begin(), key.end());
    if (!seen.insert(key).second) continue;
    faces.emplace_back(a, b, c);
  }
  if (faces.empty()) throw std::runtime_error("coarsen_mesh: no face survives; use more cells");
  // Compact: drop clusters no face uses.
  std::vector<int> used(sum.size(), -1);
  Builder out;
  std::vector<Eigen::Vector3d> colors;
  for (auto& tri : faces) {
    for (int k = 0; k < 3; ++k) {
      auto& u = used[static_cast<size_t>(tri[k])];
      if (u < 0) {
        const auto c = static_cast<size_t>(tri[k]);
        u = out.add(sum[c] / count[c]);
        colors.push_back(csum[c] / count[c]);
      }
      tri[k] = u;
    }
    out.tri(tri[0], tri[1], tri[2]);
  }
  io::TriMesh m = out.mesh();
  // Taubin smoothing over the one-ring (λ = 0.5, μ = -0.53: a low-pass filter without net shrinkage).
  std::vector<std::set<int>> nbr(static_cast<size_t>(m.vertices.rows()));
  for (Eigen::Index f = 0; f < m.faces.rows(); ++f) {
    for (int k = 0; k < 3; ++k) {
      nbr[static_cast<size_t>(m.faces(f, k))].insert(m.faces(f, (k + 1) % 3));
      nbr[static_cast<size_t>(m.faces(f, k))].insert(m.faces(f, (k + 2) % 3));
    }
  }
  for (int it = 0; it < 2 * smoothing; ++it) {
    const double w = (it % 2 == 0) ? 0.5 : -0.53;
    io::Points3 next = m.vertices;
    for (Eigen::Index i = 0; i < m.vertices.rows(); ++i) {
      const auto& n = nbr[static_cast<size_t>(i)];
      if (n.empty()) continue;
      Eigen::RowVector3d avg = Eigen::RowVector3d::Zero();
      for (int j : n) avg += m.vertices.row(j);
      avg /= static_cast<double>(n.size());
      next.row(i) += w * (avg - m.vertices.row(i));
    }
    m.vertices = next;
  }
  if (mesh.has_colors()) {
    m.colors.resize(m.vertices.rows(), 3);
    for (size_t i = 0; i < colors.size(); ++i) m.colors.row(static_cast<Eigen::Index>(i)) = colors[i].transpose();
  }
  orient_outward(m);
  return m;
}

}  // namespace handsplat::models
