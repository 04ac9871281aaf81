// Double-precision reference of the per-Gaussian steps 1-4 of the render contract and their exact
// vector-Jacobian product. Partners: kernels/raster/project_gaussians.cl, rasterize.cpp.
#include "handsplat/ref/raster/project_gaussians.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include "handsplat/ref/raster/spherical_harmonics.hpp"
#include "handsplat/render_contract.h"

namespace handsplat::ref {

namespace {

using Eigen::Matrix3d;
using Eigen::Vector3d;
using Mat23 = Eigen::Matrix<double, 2, 3>;

constexpr double kMinOpacity = HANDSPLAT_ALPHA_MIN;
constexpr double kClampFactor = HANDSPLAT_FRUSTUM_CLAMP;
constexpr double kBlur = HANDSPLAT_COV2D_BLUR;

// R(q) of a unit quaternion (w, x, y, z).
Matrix3d rotation_of(const double* q) {
  const double w = q[0], x = q[1], y = q[2], z = q[3];
  Matrix3d r;
  r << 1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),  //
      2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),   //
      2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y);
  return r;
}

struct Geometry {
  double qn[4];      // normalised quaternion
  double qnorm;      // |q| of the stored quaternion
  Matrix3d rot;      // R(qn)
  Matrix3d m;        // R(qn)·S
  Matrix3d sigma_c;  // W Σ Wᵀ
  Mat23 j;           // projection Jacobian (with the clamp)
  double lim_x, lim_y;
};

Geometry geometry(const raster::Camera& cam, const GaussiansD& g, size_t i, const Vector3d& p, bool& clamp_x,
                  bool& clamp_y) {
  Geometry geo;
  const double* q = &g.quats[4 * i];
  geo.qnorm = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  for (int k = 0; k < 4; ++k) geo.qn[k] = q[k] / geo.qnorm;
  geo.rot = rotation_of(geo.qn);
  const Vector3d s(g.scales[3 * i], g.scales[3 * i + 1], g.scales[3 * i + 2]);
  geo.m = geo.rot * s.asDiagonal();
  const Matrix3d w = cam.rotation();
  geo.sigma_c = w * (geo.m * geo.m.transpose()) * w.transpose();

  const double x = p.x(), y = p.y(), z = p.z();
  geo.lim_x = kClampFactor * cam.width / (2 * cam.fx);
  geo.lim_y = kClampFactor * cam.height / (2 * cam.fy);
  const double rx = x / z, ry = y / z;
  clamp_x = rx < -geo.lim_x || rx > geo.lim_x;
  clamp_y = ry < -geo.lim_y || ry > geo.lim_y;
  const double tx = std::clamp(rx, -geo.lim_x, geo.lim_x) * z;
  const double ty = std::clamp(ry, -geo.lim_y, geo.lim_y) * z;
  geo.j << cam.fx / z, 0, -cam.fx * tx / (z * z),  //
      0, cam.fy / z, -cam.fy * ty / (z * z);
  return geo;
}

// Unit view direction from the camera centre to μ, and |μ − centre|.
std::array<double, 3> view_dir(const raster::Camera& cam, const GaussiansD& g, size_t i, double& len) {
  const Vector3d d = Vector3d(g.means[3 * i], g.means[3 * i + 1], g.means[3 * i + 2]) - cam.centre();
  len = d.norm();
  return {d.x() / len, d.y() / len, d.z() / len};
}

}  // namespace

std::vector<ProjectedRef> project_reference(const raster::Camera& cam, const GaussiansD& g) {
  validate(cam);
  validate(g);
  const size_t n = g.size();
  const raster::ColorMode& mode = g.color_mode;
  const int nc = mode.output_channels();
  const int fpg = mode.floats_per_gaussian();
  std::vector<ProjectedRef> out(n);
  const Matrix3d w = cam.rotation();
  const Vector3d t = cam.translation();
  for (size_t i = 0; i < n; ++i) {
    ProjectedRef& pr = out[i];
    const Vector3d p = w * Vector3d(g.means[3 * i], g.means[3 * i + 1], g.means[3 * i + 2]) + t;
    pr.p = {p.x(), p.y(), p.z()};
    pr.depth = p.z();
    if (p.z() < cam.near) {
      pr.cull = CullReason::kNear;
      continue;
    }
    pr.u = cam.fx * p.x() / p.z() + cam.cx;
    pr.v = cam.fy * p.y() / p.z() + cam.cy;
    const Geometry geo = geometry(cam, g, i, p, pr.clamp_x, pr.clamp_y);
    const Eigen::Matrix2d s2 = geo.j * geo.sigma_c * geo.j.transpose() + kBlur * Eigen::Matrix2d::Identity();
    const double a = s2(0, 0), b = s2(0, 1), c = s2(1, 1);
    pr.cov2d = {a, b, c};
    const double det = a * c - b * b;
    if (!(det > 0)) {
      pr.cull = CullReason::kDet;
      continue;
    }
    pr.conic = {c / det, -b / det, a / det};
    const double o = g.opacities[i];
    if (o < kMinOpacity) {
      pr.cull = CullReason::kOpacity;
      continue;
    }
    const double extent = 2 * std::log(HANDSPLAT_ALPHA_LEVELS * o);
    pr.half_w = std::sqrt(extent * a);
    pr.half_h = std::sqrt(extent * c);
    // |i + 0.5 − u| <= half_w  ⇔  u − half_w − 0.5 <= i <= u + half_w − 0.5; compared in double
    // before the cast so a far-off centre cannot overflow an int.
    const double lo_x = std::ceil(pr.u - pr.half_w - 0.5), hi_x = std::floor(pr.u + pr.half_w - 0.5);
    const double lo_y = std::ceil(pr.v - pr.half_h - 0.5), hi_y = std::floor(pr.v + pr.half_h - 0.5);
    if (hi_x < 0 || lo_x > cam.width - 1 || hi_y < 0 || lo_y > cam.height - 1 || lo_x > hi_x || lo_y > hi_y) {
      pr.cull = CullReason::kOffImage;
      continue;
    }
    pr.x_min = static_cast<int>(std::max(lo_x, 0.0));
    pr.x_max = static_cast<int>(std::min(hi_x, cam.width - 1.0));
    pr.y_min = static_cast<int>(std::max(lo_y, 0.0));
    pr.y_max = static_cast<int>(std::min(hi_y, cam.height - 1.0));
    pr.visible = true;

    const double* col = &g.colors[static_cast<size_t>(fpg) * i];
    pr.color.assign(nc, 0.0);
    if (mode.kind == raster::ColorKind::kFeatures) {
      std::copy(col, col + nc, pr.color.begin());
    } else {
      double len = 0;
      const auto basis = sh_basis(mode.sh_degree, view_dir(cam, g, i, len));
      pr.color_clamped.assign(3, false);
      for (int ch = 0; ch < 3; ++ch) {
        double val = 0.5;
        for (int k = 0; k < mode.sh_coeffs(); ++k) val += basis[k] * col[3 * k + ch];
        pr.color_clamped[ch] = val < 0;
        pr.color[ch] = std::max(val, 0.0);
      }
    }
  }
  return out;
}

// Derivation (v_X means dL/dX; all matrices symmetric where it matters):
//   colour  SH: col_c = max(0, Σ_k Y_k(dir)·sh[k][c] + 0.5), dir = d/|d|, d = μ − centre.
//           v_sh[k][c] = Y_k·v_col_c unless clamped (then 0); v_dir = Σ_c v_col_c Σ_k sh[k][c]·∇Y_k;
//           v_d = (I − dir dirᵀ)·v_dir/|d| (Jacobian of normalisation); v_μ += v_d.
//   centre  u = fx·x/z + cx: ∂u/∂x = fx/z, ∂u/∂z = −fx·x/z²; v likewise with y, fy.  depth = z.
//   conic   (A, B, C) = (c, −b, a)/det, det = ac − b² with Σ₂ = [[a, b], [b, c]] and b one scalar:
//           ∂A/∂a = −c²/det², ∂A/∂b = 2bc/det², ∂A/∂c = −b²/det²;
//           ∂B/∂a = bc/det², ∂B/∂b = −(ac + b²)/det², ∂B/∂c = ab/det²;
//           ∂C/∂a = −b²/det², ∂C/∂b = 2ab/det², ∂C/∂c = −a²/det².
//   Σ₂ = J Σc Jᵀ + 0.3 I. With G = [[v_a, v_b/2], [v_b/2, v_c]] (so dL = tr(G dΣ₂) counts b once):
//           v_Σc = Jᵀ G J, v_J = 2 G J Σc.
//   J       J00 = fx/z, J11 = fy/z, J02 = −fx·x'/z², J12 = −fy·y'/z², x' = clamp(x/z, ±L)·z.
//           Unclamped (x' = x): ∂J02/∂x = −fx/z², ∂J02/∂z = 2fx·x/z³.
//           Clamped (x' = L·z with L the signed bound, the clamp's derivative 0): J02 = −fx·L/z, so
//           ∂J02/∂x = 0 and ∂J02/∂z = fx·L/z². (3DGS's backward uses 2fx·x'/z³ = 2fx·L/z² here, which
//           is not the derivative of its own forward; finite differences side with this one.)
//   Σc = W Σ Wᵀ: v_Σ = Wᵀ v_Σc W.   Σ = M Mᵀ, M = R S: v_M = 2 v_Σ M, v_R = v_M S, v_s_k = Σ_r R_rk v_M_rk.
//   R(qn) entry by entry (see rotation_of), giving v_qn; qn = q/|q|: v_q = (v_qn − qn (qn·v_qn))/|q|.
//   p = W μ + t: v_μ += Wᵀ v_p.
GradsRef project_backward_reference(const raster::Camera& cam, const GaussiansD& g,
                                    const std::vector<ProjectedRef>& projected,
                                    const std::vector<ProjectedGradsRef>& v) {
  validate(cam);
  validate(g);
  const size_t n = g.size();
  if (projected.size() != n || v.size() != n) {
    std::ostringstream os;
    os << "project_backward_reference: projected has " << projected.size() << " entries and v has " << v.size()
       << ", expected n = " << n;
    throw std::runtime_error(os.str());
  }
  const raster::ColorMode& mode = g.color_mode;
  const int nc = mode.output_channels();
  const int fpg = mode.floats_per_gaussian();
  GradsRef out;
  out.means.assign(3 * n, 0.0);
  out.quats.assign(4 * n, 0.0);
  out.scales.assign(3 * n, 0.0);
  out.opacities.assign(n, 0.0);
  out.colors.assign(static_cast<size_t>(fpg) * n, 0.0);
  const Matrix3d w = cam.rotation();

  for (size_t i = 0; i < n; ++i) {
    const ProjectedRef& pr = projected[i];
    if (!pr.visible) continue;
    const ProjectedGradsRef& vi = v[i];
    if (static_cast<int>(vi.color.size()) != nc) {
      std::ostringstream os;
      os << "project_backward_reference: v[" << i << "].color has " << vi.color.size() << " entries, expected " << nc;
      throw std::runtime_error(os.str());
    }
    out.opacities[i] = vi.opacity;
    Vector3d v_mu = Vector3d::Zero();

    // Colour.
    double* vcol = &out.colors[static_cast<size_t>(fpg) * i];
    if (mode.kind == raster::ColorKind::kFeatures) {
      for (int c = 0; c < nc; ++c) vcol[c] = vi.color[c];
    } else {
      double len = 0;
      const auto dir = view_dir(cam, g, i, len);
      const auto basis = sh_basis(mode.sh_degree, dir);
      const auto dbasis = sh_basis_grad(mode.sh_degree, dir);
      const double* sh = &g.colors[static_cast<size_t>(fpg) * i];
      Vector3d v_dir = Vector3d::Zero();
      for (int c = 0; c < 3; ++c) {
        if (pr.color_clamped[c]) continue;
        const double vc = vi.color[c];
        for (int k = 0; k < mode.sh_coeffs(); ++k) {
          vcol[3 * k + c] = basis[k] * vc;
          for (int a = 0; a < 3; ++a) v_dir[a] += vc * sh[3 * k + c] * dbasis[k][a];
        }
      }
      const Vector3d dv(dir[0], dir[1], dir[2]);
      v_mu += (v_dir - dv * dv.dot(v_dir)) / len;
    }

    // Centre and depth.
    const Vector3d p(pr.p[0], pr.p[1], pr.p[2]);
    const double x = p.x(), y = p.y(), z = p.z();
    Vector3d v_p(cam.fx / z * vi.u, cam.fy / z * vi.v, -cam.fx * x / (z * z) * vi.u - cam.fy * y / (z * z) * vi.v);
    v_p.z() += vi.depth;

    // Conic -> Σ₂.
    const double a = pr.cov2d[0], b = pr.cov2d[1], c = pr.cov2d[2];
    const double det = a * c - b * b, det2 = det * det;
    const double vA = vi.conic[0], vB = vi.conic[1], vC = vi.conic[2];
    const double va = (-c * c * vA + b * c * vB - b * b * vC) / det2;
    const double vb = (2 * b * c * vA - (a * c + b * b) * vB + 2 * a * b * vC) / det2;
    const double vc = (-b * b * vA + a * b * vB - a * a * vC) / det2;

    // Σ₂ -> Σc, J.
    bool clamp_x = false, clamp_y = false;
    const Geometry geo = geometry(cam, g, i, p, clamp_x, clamp_y);
    Eigen::Matrix2d gm;
    gm << va, vb / 2, vb / 2, vc;
    const Matrix3d v_sigma_c = geo.j.transpose() * gm * geo.j;
    const Mat23 v_j = 2 * gm * geo.j * geo.sigma_c;

    // J -> p.
    const double z2 = z * z, z3 = z2 * z;
    v_p.z() += -cam.fx / z2 * v_j(0, 0) - cam.fy / z2 * v_j(1, 1);
    if (clamp_x) {
      const double lx = x / z > 0 ? geo.lim_x : -geo.lim_x;
      v_p.z() += cam.fx * lx / z2 * v_j(0, 2);
    } else {
      v_p.x() += -cam.fx / z2 * v_j(0, 2);
      v_p.z() += 2 * cam.fx * x / z3 * v_j(0, 2);
    }
    if (clamp_y) {
      const double ly = y / z > 0 ? geo.lim_y : -geo.lim_y;
      v_p.z() += cam.fy * ly / z2 * v_j(1, 2);
    } else {
      v_p.y() += -cam.fy / z2 * v_j(1, 2);
      v_p.z() += 2 * cam.fy * y / z3 * v_j(1, 2);
    }
    v_mu += w.transpose() * v_p;

    // Σc -> Σ -> M -> (R, s).
    const Matrix3d v_sigma = w.transpose() * v_sigma_c * w;
    const Matrix3d v_m = 2 * v_sigma * geo.m;
    const Vector3d s(g.scales[3 * i], g.scales[3 * i + 1], g.scales[3 * i + 2]);
    const Matrix3d v_r = v_m * s.asDiagonal();
    for (int k = 0; k < 3; ++k) out.scales[3 * i + k] = geo.rot.col(k).dot(v_m.col(k));

    // R(qn) -> qn -> q.
    const double qw = geo.qn[0], qx = geo.qn[1], qy = geo.qn[2], qz = geo.qn[3];
    const Matrix3d& G = v_r;
    double vq[4];
    vq[0] = 2 * (-qz * G(0, 1) + qy * G(0, 2) + qz * G(1, 0) - qx * G(1, 2) - qy * G(2, 0) + qx * G(2, 1));
    vq[1] = 2 * (qy * G(0, 1) + qz * G(0, 2) + qy * G(1, 0) - 2 * qx * G(1, 1) - qw * G(1, 2) + qz * G(2, 0) +
                 qw * G(2, 1) - 2 * qx * G(2, 2));
    vq[2] = 2 * (-2 * qy * G(0, 0) + qx * G(0, 1) + qw * G(0, 2) + qx * G(1, 0) + qz * G(1, 2) - qw * G(2, 0) +
                 qz * G(2, 1) - 2 * qy * G(2, 2));
    vq[3] = 2 * (-2 * qz * G(0, 0) - qw * G(0, 1) + qx * G(0, 2) + qw * G(1, 0) - 2 * qz * G(1, 1) + qy * G(1, 2) +
                 qx * G(2, 0) + qy * G(2, 1));
    const double dot = qw * vq[0] + qx * vq[1] + qy * vq[2] + qz * vq[3];
    for (int k = 0; k < 4; ++k) out.quats[4 * i + k] = (vq[k] - geo.qn[k] * dot) / geo.qnorm;

    for (int k = 0; k < 3; ++k) out.means[3 * i + k] = v_mu[k];
  }
  return out;
}

}  // namespace handsplat::ref
