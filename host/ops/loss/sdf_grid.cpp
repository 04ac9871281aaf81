// Signed-distance grid of a closed triangle mesh (include/handsplat/ops/loss/sdf_grid.hpp): exact node
// distances through an AABB tree, signs from winding numbers along the grid lines, trilinear sampling.
// Partners: host/ops/loss/penetration_loss.cpp, tests/ops/test_loss_penetration.cpp.
#include "handsplat/ops/loss/sdf_grid.hpp"

#include <fmt/format.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <stdexcept>
#include <utility>

namespace handsplat::ops {

namespace {

using Vec3 = Eigen::Vector3d;

double segment_distance2(const Vec3& p, const Vec3& a, const Vec3& b, Vec3* closest) {
  const Vec3 ab = b - a;
  const double l2 = ab.squaredNorm();
  const double t = l2 > 0 ? std::clamp((p - a).dot(ab) / l2, 0.0, 1.0) : 0.0;
  const Vec3 q = a + t * ab;
  if (closest) *closest = q;
  return (p - q).squaredNorm();
}

// Squared distance; Ericson's region tests, with the three edges as a fallback for degenerate faces
// (whose barycentric denominator vanishes).
double point_triangle_distance2(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c, Vec3* closest) {
  const Vec3 ab = b - a, ac = c - a, ap = p - a;
  if (ab.cross(ac).squaredNorm() <=
      1e-30 * std::max(ab.squaredNorm(), ac.squaredNorm()) * std::max(ab.squaredNorm(), ac.squaredNorm())) {
    Vec3 q1, q2, q3;
    const double d1 = segment_distance2(p, a, b, &q1), d2 = segment_distance2(p, b, c, &q2),
                 d3 = segment_distance2(p, c, a, &q3);
    const double d = std::min({d1, d2, d3});
    if (closest) *closest = d == d1 ? q1 : d == d2 ? q2 : q3;
    return d;
  }
  auto done = [&](const Vec3& q) {
    if (closest) *closest = q;
    return (p - q).squaredNorm();
  };
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return done(a);
  const Vec3 bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return done(b);
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return done(a + (d1 / (d1 - d3)) * ab);
  const Vec3 cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return done(c);
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return done(a + (d2 / (d2 - d6)) * ac);
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && d4 - d3 >= 0 && d5 - d6 >= 0) return done(b + ((d4 - d3) / ((d4 - d3) + (d5 - d6))) * (c - b));
  const double denom = 1.0 / (va + vb + vc);
  return done(a + ab * (vb * denom) + ac * (vc * denom));
}

// Bounding-volume hierarchy over the faces for nearest-triangle queries (branch and bound, nearer child
// first). Leaves hold up to kLeaf faces, stored in tree order with their boxes and planes, so a leaf is
// one contiguous read; a face is measured only when its box and its plane are both nearer than the
// bound (the plane distance is a lower bound of the face distance, and a tight one for the faces that
// look at a point deep inside a round object, which boxes alone let through).
class FaceTree {
 public:
  FaceTree(const SdfVertices& v, const SdfFaces& f) {
    const size_t n = static_cast<size_t>(f.rows());
    std::vector<Face> faces(n);
    std::vector<Vec3> centroid(n);
    for (size_t i = 0; i < n; ++i) {
      Face& q = faces[i];
      q.id = static_cast<int>(i);
      q.a = v.row(f(static_cast<Eigen::Index>(i), 0)).transpose();
      q.b = v.row(f(static_cast<Eigen::Index>(i), 1)).transpose();
      q.c = v.row(f(static_cast<Eigen::Index>(i), 2)).transpose();
      const Vec3 nrm = (q.b - q.a).cross(q.c - q.a);
      q.normal = nrm.norm() > 0 ? Vec3(nrm.normalized()) : Vec3::Zero();  // zero: no plane bound
      q.box = Box::of(q.a, q.b, q.c);
      centroid[i] = (q.a + q.b + q.c) / 3.0;
    }
    std::vector<int> order(n);
    std::iota(order.begin(), order.end(), 0);
    nodes_.reserve(2 * n / kLeaf + 2);
    build(order, centroid, faces, 0, static_cast<int>(n));
    faces_.reserve(n);
    for (const int i : order) faces_.push_back(faces[static_cast<size_t>(i)]);
    slot_.resize(n);
    for (size_t k = 0; k < n; ++k) slot_[static_cast<size_t>(faces_[k].id)] = static_cast<int>(k);
  }

  double distance2(const Vec3& p, int face) const {
    const Face& q = faces_[static_cast<size_t>(slot_[static_cast<size_t>(face)])];
    return point_triangle_distance2(p, q.a, q.b, q.c, nullptr);
  }

  // Squared distance to the nearest face below bound2 (bound2 itself when none is nearer); `face`
  // receives that face (unchanged when none is nearer).
  double nearest2(const Vec3& p, double bound2, int& face) const {
    double best = bound2;
    int stack[128];
    int top = 0;
    stack[top++] = 0;
    while (top > 0) {
      const Node& n = nodes_[static_cast<size_t>(stack[--top])];
      if (n.box.distance2(p) >= best) continue;
      if (n.count > 0) {
        for (int k = n.first; k < n.first + n.count; ++k) {
          const Face& q = faces_[static_cast<size_t>(k)];
          if (q.box.distance2(p) >= best) continue;
          const double plane = q.normal.dot(p - q.a);
          if (plane * plane >= best) continue;
          const double d2 = point_triangle_distance2(p, q.a, q.b, q.c, nullptr);
          if (d2 < best) best = d2, face = q.id;
        }
        continue;
      }
      const double dl = nodes_[static_cast<size_t>(n.left)].box.distance2(p);
      const double dr = nodes_[static_cast<size_t>(n.right)].box.distance2(p);
      // Push the farther child first so the nearer one is searched first and tightens the bound.
      if (dl < dr) {
        if (dr < best) stack[top++] = n.right;
        if (dl < best) stack[top++] = n.left;
      } else {
        if (dl < best) stack[top++] = n.left;
        if (dr < best) stack[top++] = n.right;
      }
    }
    return best;
  }

 private:
  static constexpr int kLeaf = 4;
  struct Box {
    double lo[3] = {0, 0, 0}, hi[3] = {0, 0, 0};
    double distance2(const Vec3& p) const {  // squared distance from p to the box, 0 inside
      double d = 0;
      for (int a = 0; a < 3; ++a) {
        const double below = lo[a] - p[a], above = p[a] - hi[a];
        const double e = below > 0 ? below : above > 0 ? above : 0.0;
        d += e * e;
      }
      return d;
    }
    static Box of(const Vec3& a, const Vec3& b, const Vec3& c) {
      Box r;
      for (int k = 0; k < 3; ++k) r.lo[k] = std::min({a[k], b[k], c[k]}), r.hi[k] = std::max({a[k], b[k], c[k]});
      return r;
    }
    void extend(const Box& o) {
      for (int k = 0; k < 3; ++k) lo[k] = std::min(lo[k], o.lo[k]), hi[k] = std::max(hi[k], o.hi[k]);
    }
  };
  struct Face {
    Vec3 a, b, c, normal;
    Box box;
    int id = 0;
  };
  struct Node {
    Box box;
    int left = -1, right = -1, first = 0, count = 0;
  };

  // Median split along the longest axis of the centroids' box; leaves index `order` (tree order).
  int build(std::vector<int>& order, const std::vector<Vec3>& centroid, const std::vector<Face>& faces, int first,
            int last) {
    const int id = static_cast<int>(nodes_.size());
    nodes_.emplace_back();
    Box box = faces[static_cast<size_t>(order[static_cast<size_t>(first)])].box;
    Eigen::AlignedBox3d cbox;
    for (int k = first; k < last; ++k) {
      box.extend(faces[static_cast<size_t>(order[static_cast<size_t>(k)])].box);
      cbox.extend(centroid[static_cast<size_t>(order[static_cast<size_t>(k)])]);
    }
    nodes_[static_cast<size_t>(id)].box = box;
    if (last - first <= kLeaf) {
      nodes_[static_cast<size_t>(id)].first = first;
      nodes_[static_cast<size_t>(id)].count = last - first;
      return id;
    }
    int axis = 0;
    cbox.sizes().maxCoeff(&axis);
    const int mid = (first + last) / 2;
    std::nth_element(order.begin() + first, order.begin() + mid, order.begin() + last, [&](int x, int y) {
      return centroid[static_cast<size_t>(x)][axis] < centroid[static_cast<size_t>(y)][axis];
    });
    const int l = build(order, centroid, faces, first, mid);
    const int r = build(order, centroid, faces, mid, last);
    nodes_[static_cast<size_t>(id)].left = l;
    nodes_[static_cast<size_t>(id)].right = r;
    return id;
  }

  std::vector<Node> nodes_;
  std::vector<Face> faces_;  // tree order
  std::vector<int> slot_;    // face id → position in faces_
};

// Orientation of the 2-D points (x1, y1), (x2, y2) about the origin, tie-broken (simulation of
// simplicity, as in Bridson's SDFGen) so that a ray through an edge or a vertex shared by two faces
// counts for exactly one of them. 0 only when the two points coincide.
int orientation(double x1, double y1, double x2, double y2, double& twice_signed_area) {
  twice_signed_area = y1 * x2 - x1 * y2;
  if (twice_signed_area > 0) return 1;
  if (twice_signed_area < 0) return -1;
  if (y2 > y1) return 1;
  if (y2 < y1) return -1;
  if (x1 > x2) return 1;
  if (x1 < x2) return -1;
  return 0;
}

// Whether (x0, y0) is inside the triangle (x1..x3, y1..y3); its barycentric weights and the projected
// triangle's orientation (the sign of the crossing) when it is.
bool point_in_triangle_2d(double x0, double y0, double x1, double y1, double x2, double y2, double x3, double y3,
                          Vec3& bary, int& sign) {
  x1 -= x0, x2 -= x0, x3 -= x0;
  y1 -= y0, y2 -= y0, y3 -= y0;
  double a, b, c;
  const int sa = orientation(x2, y2, x3, y3, a);
  if (sa == 0) return false;
  if (orientation(x3, y3, x1, y1, b) != sa) return false;
  if (orientation(x1, y1, x2, y2, c) != sa) return false;
  const double sum = a + b + c;
  if (sum == 0) return false;  // a degenerate face seen edge-on: no crossing
  bary = Vec3(a, b, c) / sum;
  sign = sa;
  return true;
}

}  // namespace

double point_triangle_distance(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                               const Eigen::Vector3d& c, Eigen::Vector3d* closest) {
  return std::sqrt(point_triangle_distance2(p, a, b, c, closest));
}

SdfGrid::SdfGrid(const SdfVertices& vertices, const SdfFaces& faces, const SdfGridOptions& options) {
  if (options.margin_cells < 1 || options.cells > 1024 || options.cells < 2 * options.margin_cells + 1)
    throw std::invalid_argument(
        fmt::format("SdfGrid: {} cells with a margin of {} cells: expected a margin >= 1 and "
                    "2 * margin < cells <= 1024",
                    options.cells, options.margin_cells));
  if (faces.rows() < 1) throw std::invalid_argument("SdfGrid: the mesh has no faces");
  Eigen::AlignedBox3d bounds;
  for (Eigen::Index f = 0; f < faces.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      const int v = faces(f, k);
      if (v < 0 || v >= vertices.rows())
        throw std::invalid_argument(
            fmt::format("SdfGrid: face {} has vertex index {}, expected 0..{}", f, v, vertices.rows() - 1));
      if (!vertices.row(v).allFinite()) throw std::invalid_argument(fmt::format("SdfGrid: vertex {} is not finite", v));
      bounds.extend(Vec3(vertices.row(v).transpose()));
    }
  const Vec3 extent = bounds.sizes();
  const double longest = extent.maxCoeff();
  if (!(longest > 0) || !std::isfinite(longest))
    throw std::invalid_argument(fmt::format("SdfGrid: the mesh's bounding box has extent {}, expected > 0", longest));

  const int margin = options.margin_cells;
  h_ = longest / (options.cells - 2 * margin);
  for (int a = 0; a < 3; ++a) {
    // The longest axis gets exactly `cells`; the others the fewest cells that cover the box plus margins.
    const int inner = extent[a] == longest ? options.cells - 2 * margin
                                           : std::max(1, static_cast<int>(std::ceil(extent[a] / h_ - 1e-9)));
    nodes_[a] = inner + 2 * margin + 1;
    origin_[a] = bounds.center()[a] - 0.5 * (nodes_[a] - 1) * h_;
  }
  const size_t total = static_cast<size_t>(nodes_[0]) * nodes_[1] * nodes_[2];
  values_.assign(total, 0.0);

  // Unsigned distances. The nearest faces of the three preceding neighbours are almost always this
  // node's too: their exact distances give a tight first bound, and the tree search only visits boxes
  // nearer than that.
  const FaceTree tree(vertices, faces);
  const double inf = std::numeric_limits<double>::infinity();
  std::vector<int> nearest(total, -1);
  for (int k = 0; k < nodes_[2]; ++k)
    for (int j = 0; j < nodes_[1]; ++j)
      for (int i = 0; i < nodes_[0]; ++i) {
        const Vec3 p = node_position(i, j, k);
        double best = inf;
        int face = -1;
        for (const int n : {i > 0 ? nearest[index(i - 1, j, k)] : -1, j > 0 ? nearest[index(i, j - 1, k)] : -1,
                            k > 0 ? nearest[index(i, j, k - 1)] : -1}) {
          if (n < 0 || n == face) continue;
          const double d2 = tree.distance2(p, n);
          if (d2 < best) best = d2, face = n;
        }
        best = tree.nearest2(p, best, face);
        nearest[index(i, j, k)] = face;
        values_[index(i, j, k)] = std::sqrt(best);
      }

  // Signs: along the lines of axis a, the winding number at a node is the signed count of crossings of
  // the surface before it. A node is inside where at least two of the three axes say so.
  std::vector<unsigned char> votes(total, 0);
  for (int a = 0; a < 3; ++a) {
    const int b = (a + 1) % 3, c = (a + 2) % 3;
    const int nb = nodes_[b], nc = nodes_[c];
    std::vector<std::vector<std::pair<double, int>>> lines(static_cast<size_t>(nb) * nc);
    for (Eigen::Index f = 0; f < faces.rows(); ++f) {
      Vec3 p[3];
      for (int q = 0; q < 3; ++q) p[q] = vertices.row(faces(f, q)).transpose();
      const double lo_b = std::min({p[0][b], p[1][b], p[2][b]}), hi_b = std::max({p[0][b], p[1][b], p[2][b]});
      const double lo_c = std::min({p[0][c], p[1][c], p[2][c]}), hi_c = std::max({p[0][c], p[1][c], p[2][c]});
      const int jb0 = std::max(0, static_cast<int>(std::ceil((lo_b - origin_[b]) / h_)));
      const int jb1 = std::min(nb - 1, static_cast<int>(std::floor((hi_b - origin_[b]) / h_)));
      const int jc0 = std::max(0, static_cast<int>(std::ceil((lo_c - origin_[c]) / h_)));
      const int jc1 = std::min(nc - 1, static_cast<int>(std::floor((hi_c - origin_[c]) / h_)));
      for (int jc = jc0; jc <= jc1; ++jc)
        for (int jb = jb0; jb <= jb1; ++jb) {
          const double yb = origin_[b] + jb * h_, yc = origin_[c] + jc * h_;
          Vec3 w;
          int sign = 0;
          if (!point_in_triangle_2d(yb, yc, p[0][b], p[0][c], p[1][b], p[1][c], p[2][b], p[2][c], w, sign)) continue;
          const double x = w[0] * p[0][a] + w[1] * p[1][a] + w[2] * p[2][a];
          lines[static_cast<size_t>(jc) * nb + jb].emplace_back(x, sign);
        }
    }
    for (int jc = 0; jc < nc; ++jc)
      for (int jb = 0; jb < nb; ++jb) {
        auto& line = lines[static_cast<size_t>(jc) * nb + jb];
        if (line.empty()) continue;
        std::sort(line.begin(), line.end());
        int winding = 0;
        size_t next = 0;
        for (int i = 0; i < nodes_[a]; ++i) {
          const double x = origin_[a] + i * h_;
          while (next < line.size() && line[next].first < x) winding += line[next++].second;
          if (winding != 0) {
            int idx[3];
            idx[a] = i, idx[b] = jb, idx[c] = jc;
            ++votes[index(idx[0], idx[1], idx[2])];
          }
        }
      }
  }
  for (size_t n = 0; n < total; ++n)
    if (votes[n] >= 2) values_[n] = -values_[n];
}

SdfSample SdfGrid::sample(const Eigen::Vector3d& x) const {
  if (values_.empty()) throw std::logic_error("SdfGrid::sample: the grid is empty");
  if (!x.allFinite())
    throw std::invalid_argument(fmt::format("SdfGrid::sample: the point ({}, {}, {}) is not finite", x[0], x[1], x[2]));
  const Vec3 u = (x - origin_) / h_;
  Vec3 uc;
  int i[3];
  double f[3];
  bool clamped[3];
  for (int a = 0; a < 3; ++a) {
    const int n = nodes_[a] - 1;
    uc[a] = std::clamp(u[a], 0.0, static_cast<double>(n));
    clamped[a] = uc[a] != u[a];
    i[a] = std::min(static_cast<int>(std::floor(uc[a])), n - 1);
    f[a] = uc[a] - i[a];
  }
  double v[2][2][2];
  for (int dz = 0; dz < 2; ++dz)
    for (int dy = 0; dy < 2; ++dy)
      for (int dx = 0; dx < 2; ++dx) v[dz][dy][dx] = values_[index(i[0] + dx, i[1] + dy, i[2] + dz)];
  const double fx = f[0], fy = f[1], fz = f[2];
  const double gx = 1 - fx, gy = 1 - fy, gz = 1 - fz;
  SdfSample s;
  s.distance = gz * (gy * (gx * v[0][0][0] + fx * v[0][0][1]) + fy * (gx * v[0][1][0] + fx * v[0][1][1])) +
               fz * (gy * (gx * v[1][0][0] + fx * v[1][0][1]) + fy * (gx * v[1][1][0] + fx * v[1][1][1]));
  s.gradient[0] = gz * (gy * (v[0][0][1] - v[0][0][0]) + fy * (v[0][1][1] - v[0][1][0])) +
                  fz * (gy * (v[1][0][1] - v[1][0][0]) + fy * (v[1][1][1] - v[1][1][0]));
  s.gradient[1] = gz * (gx * (v[0][1][0] - v[0][0][0]) + fx * (v[0][1][1] - v[0][0][1])) +
                  fz * (gx * (v[1][1][0] - v[1][0][0]) + fx * (v[1][1][1] - v[1][0][1]));
  s.gradient[2] = gy * (gx * (v[1][0][0] - v[0][0][0]) + fx * (v[1][0][1] - v[0][0][1])) +
                  fy * (gx * (v[1][1][0] - v[0][1][0]) + fx * (v[1][1][1] - v[0][1][1]));
  s.gradient /= h_;
  if (clamped[0] || clamped[1] || clamped[2]) {
    // d(x) = |x − c(x)| + d_grid(c(x)), c the projection onto the box: along a clamped axis c does not
    // move, so only the first term's gradient remains there.
    const Vec3 delta = x - (origin_ + h_ * uc);
    const double r = delta.norm();
    for (int a = 0; a < 3; ++a)
      if (clamped[a]) s.gradient[a] = 0;
    s.distance += r;
    if (r > 0) s.gradient += delta / r;
  }
  return s;
}

}  // namespace handsplat::ops
