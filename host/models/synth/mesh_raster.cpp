// Z-buffer triangle rasterizer (include/handsplat/models/synth/mesh_raster.hpp): a visibility pass that
// keeps per pixel the nearest triangle and its perspective-correct barycentrics, then a shading pass
// over the visible pixels only. Tested against a hand-computed triangle in tests/models/test_mesh_raster.cpp.
#include "handsplat/models/synth/mesh_raster.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "handsplat/models/object_model.hpp"

namespace handsplat::models::synth {

namespace {

// Edge function of q against the directed edge a -> b (positive on the left in y-down pixel space for a
// positively oriented triangle). Evaluated with the end points in a canonical order, so the two
// triangles sharing an edge get exactly opposite values and a pixel centre on the edge is never lost
// or covered twice through rounding.
double edge(const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& q) {
  const bool swap = (b.x() < a.x()) || (b.x() == a.x() && b.y() < a.y());
  const Eigen::Vector2d& s = swap ? b : a;
  const Eigen::Vector2d& e = swap ? a : b;
  const double v = (e.x() - s.x()) * (q.y() - s.y()) - (e.y() - s.y()) * (q.x() - s.x());
  return swap ? -v : v;
}

// Tie rule for a pixel centre exactly on the directed edge a -> b: the edge owns it when it points down,
// or exactly horizontally to the left. Reversing the edge flips the answer, so of the two triangles
// sharing an edge exactly one owns the centres on it.
bool owns(const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  const double dx = b.x() - a.x(), dy = b.y() - a.y();
  return dy > 0 || (dy == 0 && dx < 0);
}

bool inside(double w, const Eigen::Vector2d& a, const Eigen::Vector2d& b) { return w > 0 || (w == 0 && owns(a, b)); }

struct Fragment {
  int mesh = -1;
  int face = -1;
  double b[3] = {0, 0, 0};  // perspective-correct barycentrics of the face's vertices 0, 1, 2
};

}  // namespace

cv::Mat MeshImage::to_rgb8() const {
  cv::Mat out(height, width, CV_8UC3);
  for (int y = 0; y < height; ++y) {
    auto* row = out.ptr<cv::Vec3b>(y);
    for (int x = 0; x < width; ++x) {
      for (int c = 0; c < 3; ++c)
        row[x][c] = static_cast<uint8_t>(std::lround(std::clamp(r(x, y, c), 0.0f, 1.0f) * 255.0f));
    }
  }
  return out;
}

cv::Mat MeshImage::mask(int mesh_id) const {
  cv::Mat out(height, width, CV_8UC1);
  for (int y = 0; y < height; ++y) {
    auto* row = out.ptr<uint8_t>(y);
    for (int x = 0; x < width; ++x) row[x] = id_at(x, y) == mesh_id ? 1 : 0;
  }
  return out;
}

MeshImage render_meshes(const raster::Camera& camera, const std::vector<RasterMesh>& meshes, const Shading& shading) {
  const int W = camera.width, H = camera.height;
  if (W <= 0 || H <= 0) throw std::runtime_error(fmt::format("render_meshes: image size {}x{} is empty", W, H));
  const size_t npix = static_cast<size_t>(W) * static_cast<size_t>(H);
  MeshImage img;
  img.width = W;
  img.height = H;
  img.depth.assign(npix, std::numeric_limits<float>::infinity());
  img.id.assign(npix, 0);
  std::vector<double> zbuf(npix, std::numeric_limits<double>::infinity());
  std::vector<Fragment> frag(npix);

  const Eigen::Matrix3d R = camera.rotation();
  const Eigen::Vector3d t = camera.translation();
  std::vector<io::Points3> cam_vertices(meshes.size());
  for (size_t m = 0; m < meshes.size(); ++m) {
    const RasterMesh& mesh = meshes[m];
    if (mesh.id <= 0)
      throw std::runtime_error(fmt::format("render_meshes: mesh {} has id {}, expected > 0", m, mesh.id));
    const auto nv = mesh.vertices.rows();
    if ((mesh.colors.rows() != 0 && mesh.colors.rows() != nv) ||
        (mesh.tex_coords.rows() != 0 && mesh.tex_coords.rows() != nv))
      throw std::runtime_error(
          fmt::format("render_meshes: mesh {} has {} vertices but {} colours and {} texture "
                      "coordinates, expected one per vertex (or none)",
                      m, nv, mesh.colors.rows(), mesh.tex_coords.rows()));
    for (Eigen::Index f = 0; f < mesh.faces.rows(); ++f)
      for (int k = 0; k < 3; ++k)
        if (mesh.faces(f, k) < 0 || mesh.faces(f, k) >= nv)
          throw std::runtime_error(
              fmt::format("render_meshes: mesh {} face {} references vertex {} of {}", m, f, mesh.faces(f, k), nv));
    io::Points3& X = cam_vertices[m];
    X = mesh.vertices * R.transpose();
    X.rowwise() += t.transpose();
    for (Eigen::Index f = 0; f < mesh.faces.rows(); ++f) {
      Eigen::Vector2d p[3];
      double z[3];
      bool ok = true;
      for (int k = 0; k < 3; ++k) {
        const auto row = X.row(mesh.faces(f, k));
        z[k] = row.z();
        if (!(z[k] >= camera.near) || !row.allFinite()) {
          ok = false;
          break;
        }
        p[k] = {camera.fx * row.x() / z[k] + camera.cx, camera.fy * row.y() / z[k] + camera.cy};
      }
      if (!ok) continue;
      // Orient positively: (a, b, c) index the face's vertices so that edge(a, b, c) > 0.
      int a = 0, b = 1, c = 2;
      double area = edge(p[0], p[1], p[2]);
      if (area < 0) {
        std::swap(b, c);
        area = -area;
      }
      if (!(area > 1e-12)) continue;
      const double minx = std::min({p[0].x(), p[1].x(), p[2].x()}), maxx = std::max({p[0].x(), p[1].x(), p[2].x()});
      const double miny = std::min({p[0].y(), p[1].y(), p[2].y()}), maxy = std::max({p[0].y(), p[1].y(), p[2].y()});
      // Pixel i is covered when its centre i + 0.5 lies in [min, max].
      const int x0 = std::max(0, static_cast<int>(std::ceil(minx - 0.5)));
      const int x1 = std::min(W - 1, static_cast<int>(std::floor(maxx - 0.5)));
      const int y0 = std::max(0, static_cast<int>(std::ceil(miny - 0.5)));
      const int y1 = std::min(H - 1, static_cast<int>(std::floor(maxy - 0.5)));
      for (int y = y0; y <= y1; ++y) {
        for (int x = x0; x <= x1; ++x) {
          const Eigen::Vector2d q(x + 0.5, y + 0.5);
          const double wa = edge(p[b], p[c], q), wb = edge(p[c], p[a], q), wc = edge(p[a], p[b], q);
          if (!inside(wa, p[b], p[c]) || !inside(wb, p[c], p[a]) || !inside(wc, p[a], p[b])) continue;
          // Screen-space weights l_k interpolate 1/z linearly; attributes need l_k / z_k renormalised.
          double l[3];
          l[a] = wa / area;
          l[b] = wb / area;
          l[c] = wc / area;
          const double inv_z = l[0] / z[0] + l[1] / z[1] + l[2] / z[2];
          const double depth = 1.0 / inv_z;
          const size_t pix = static_cast<size_t>(y) * W + x;
          if (!(depth < zbuf[pix])) continue;
          zbuf[pix] = depth;
          Fragment& fr = frag[pix];
          fr.mesh = static_cast<int>(m);
          fr.face = static_cast<int>(f);
          for (int k = 0; k < 3; ++k) fr.b[k] = l[k] / z[k] * depth;
        }
      }
    }
  }

  // Shading pass.
  std::vector<io::Points3> normals(meshes.size());
  for (size_t m = 0; m < meshes.size(); ++m) {
    io::TriMesh tm;
    tm.vertices = cam_vertices[m];
    tm.faces = meshes[m].faces;
    normals[m] = mesh_vertex_normals(tm);
  }
  const Eigen::Vector3d L = shading.light_direction.normalized();
  img.rgb.assign(npix * 3, 0.0f);
  for (size_t pix = 0; pix < npix; ++pix) {
    const Fragment& fr = frag[pix];
    Eigen::Vector3d colour = shading.background;
    if (fr.mesh >= 0) {
      const RasterMesh& mesh = meshes[static_cast<size_t>(fr.mesh)];
      const io::Points3& X = cam_vertices[static_cast<size_t>(fr.mesh)];
      const io::Points3& N = normals[static_cast<size_t>(fr.mesh)];
      Eigen::Vector3d albedo = Eigen::Vector3d::Zero(), n = Eigen::Vector3d::Zero(), pos = Eigen::Vector3d::Zero(),
                      tex = Eigen::Vector3d::Zero();
      int vid[3];
      for (int k = 0; k < 3; ++k) {
        vid[k] = mesh.faces(fr.face, k);
        albedo +=
            fr.b[k] * (mesh.colors.rows() ? Eigen::Vector3d(mesh.colors.row(vid[k])) : Eigen::Vector3d::Constant(0.7));
        n += fr.b[k] * Eigen::Vector3d(N.row(vid[k]));
        pos += fr.b[k] * Eigen::Vector3d(X.row(vid[k]));
        if (mesh.tex_coords.rows()) tex += fr.b[k] * Eigen::Vector3d(mesh.tex_coords.row(vid[k]));
      }
      if (mesh.texture) albedo = mesh.texture(tex, albedo);
      const Eigen::Vector3d ng = (Eigen::Vector3d(X.row(vid[1])) - Eigen::Vector3d(X.row(vid[0])))
                                     .cross(Eigen::Vector3d(X.row(vid[2])) - Eigen::Vector3d(X.row(vid[0])));
      if (n.norm() < 1e-12) n = ng;
      n.normalize();
      if (ng.dot(-pos) < 0) n = -n;  // the back side of an open surface is seen: light it as a front
      const double shade =
          shading.model == ShadingModel::kFlat ? 1.0 : shading.ambient + shading.diffuse * std::max(0.0, n.dot(L));
      colour = albedo * shade;
      img.depth[pix] = static_cast<float>(zbuf[pix]);
      img.id[pix] = mesh.id;
    }
    for (int c = 0; c < 3; ++c)
      img.rgb[pix * 3 + static_cast<size_t>(c)] = static_cast<float>(std::clamp(colour[c], 0.0, 1.0));
  }
  return img;
}

MeshImage downsample(const MeshImage& in, int factor) {
  if (factor < 1 || in.width % factor != 0 || in.height % factor != 0)
    throw std::runtime_error(
        fmt::format("downsample: {}x{} is not divisible by factor {}", in.width, in.height, factor));
  if (factor == 1) return in;
  MeshImage out;
  out.width = in.width / factor;
  out.height = in.height / factor;
  const size_t npix = static_cast<size_t>(out.width) * static_cast<size_t>(out.height);
  out.rgb.assign(npix * 3, 0.0f);
  out.depth.assign(npix, std::numeric_limits<float>::infinity());
  out.id.assign(npix, 0);
  std::vector<std::pair<int, int>> counts;  // (id, count)
  std::vector<float> nearest;
  const float inv = 1.0f / static_cast<float>(factor * factor);
  for (int y = 0; y < out.height; ++y) {
    for (int x = 0; x < out.width; ++x) {
      counts.clear();
      nearest.clear();
      float sum[3] = {0, 0, 0};
      for (int sy = 0; sy < factor; ++sy) {
        for (int sx = 0; sx < factor; ++sx) {
          const int ix = x * factor + sx, iy = y * factor + sy;
          for (int c = 0; c < 3; ++c) sum[c] += in.r(ix, iy, c);
          const int id = in.id_at(ix, iy);
          const float z = in.z(ix, iy);
          size_t k = 0;
          while (k < counts.size() && counts[k].first != id) ++k;
          if (k == counts.size()) {
            counts.emplace_back(id, 0);
            nearest.push_back(std::numeric_limits<float>::infinity());
          }
          ++counts[k].second;
          nearest[k] = std::min(nearest[k], z);
        }
      }
      size_t best = 0;
      for (size_t k = 1; k < counts.size(); ++k) {
        if (counts[k].second > counts[best].second ||
            (counts[k].second == counts[best].second && nearest[k] < nearest[best]))
          best = k;
      }
      const size_t pix = static_cast<size_t>(y) * out.width + x;
      for (int c = 0; c < 3; ++c) out.rgb[pix * 3 + static_cast<size_t>(c)] = sum[c] * inv;
      out.id[pix] = counts[best].first;
      out.depth[pix] = counts[best].first == 0 ? std::numeric_limits<float>::infinity() : nearest[best];
    }
  }
  return out;
}

}  // namespace handsplat::models::synth
