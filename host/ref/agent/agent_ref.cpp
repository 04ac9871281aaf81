// Double-precision references of kernels/agent/*.cl (triplane sampling, dense layers, heads, posing) and
// their vjps, written loop by loop so they read as the maths. Partners: include/handsplat/ref/agent/
// agent_ref.hpp, tests/ref/test_agent_reference.cpp (finite differences), tests/ops/test_agent_*.cpp.
#include "handsplat/ref/agent/agent_ref.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace handsplat::ref {
namespace {

constexpr int kPlaneAxes[3][2] = {{0, 1}, {0, 2}, {1, 2}};

// Texel coordinate along one axis: base texel i0 in [0, R-2], fraction f, and dp/dx (0 when clamped).
struct AxisSample {
  int i0;
  double f;
  double dpdx;
};

AxisSample axis_sample(double x, double lo, double hi, int R) {
  const double scale = (R - 1) / (hi - lo);
  const double p_raw = (x - lo) * scale;
  const double p = std::clamp(p_raw, 0.0, static_cast<double>(R - 1));
  const int i0 = std::min(static_cast<int>(std::floor(p)), R - 2);
  return {i0, p - i0, (p_raw > 0.0 && p_raw < R - 1) ? scale : 0.0};
}

void check_shape(const TriplaneShape& s) {
  if (s.resolution < 2 || s.channels < 1)
    throw std::invalid_argument("TriplaneShape: resolution " + std::to_string(s.resolution) + " and channels " +
                                std::to_string(s.channels) + ", expected R >= 2 and C >= 1");
  for (int a = 0; a < 3; ++a)
    if (!(s.hi[a] > s.lo[a]))
      throw std::invalid_argument("TriplaneShape: empty bounding box on axis " + std::to_string(a));
}

Eigen::Vector4d qv(const std::vector<double>& v, size_t i) { return {v[i], v[i + 1], v[i + 2], v[i + 3]}; }
Eigen::Vector4d conj(const Eigen::Vector4d& q) { return {q[0], -q[1], -q[2], -q[3]}; }

}  // namespace

std::vector<double> triplane_sample(const TriplaneShape& s, const std::vector<double>& planes,
                                    const std::vector<double>& points) {
  check_shape(s);
  const int R = s.resolution, C = s.channels;
  if (planes.size() != s.plane_floats()) throw std::invalid_argument("triplane_sample: planes size mismatch");
  const size_t n = points.size() / 3;
  std::vector<double> out(n * 3 * C, 0.0);
  for (size_t g = 0; g < n; ++g)
    for (int p = 0; p < 3; ++p) {
      const int a = kPlaneAxes[p][0], b = kPlaneAxes[p][1];
      const AxisSample sa = axis_sample(points[g * 3 + a], s.lo[a], s.hi[a], R);
      const AxisSample sb = axis_sample(points[g * 3 + b], s.lo[b], s.hi[b], R);
      const double wts[4] = {(1 - sa.f) * (1 - sb.f), sa.f * (1 - sb.f), (1 - sa.f) * sb.f, sa.f * sb.f};
      const size_t tex[4] = {static_cast<size_t>(sb.i0) * R + sa.i0, static_cast<size_t>(sb.i0) * R + sa.i0 + 1,
                             static_cast<size_t>(sb.i0 + 1) * R + sa.i0,
                             static_cast<size_t>(sb.i0 + 1) * R + sa.i0 + 1};
      for (int c = 0; c < C; ++c) {
        double v = 0;
        for (int k = 0; k < 4; ++k) v += wts[k] * planes[((static_cast<size_t>(p) * R * R) + tex[k]) * C + c];
        out[g * 3 * C + p * C + c] = v;
      }
    }
  return out;
}

void triplane_sample_vjp(const TriplaneShape& s, const std::vector<double>& planes, const std::vector<double>& points,
                         const std::vector<double>& v_feats, std::vector<double>& v_planes,
                         std::vector<double>& v_points) {
  check_shape(s);
  const int R = s.resolution, C = s.channels;
  const size_t n = points.size() / 3;
  v_planes.resize(s.plane_floats(), 0.0);
  v_points.resize(n * 3, 0.0);
  for (size_t g = 0; g < n; ++g)
    for (int p = 0; p < 3; ++p) {
      const int a = kPlaneAxes[p][0], b = kPlaneAxes[p][1];
      const AxisSample sa = axis_sample(points[g * 3 + a], s.lo[a], s.hi[a], R);
      const AxisSample sb = axis_sample(points[g * 3 + b], s.lo[b], s.hi[b], R);
      const double wts[4] = {(1 - sa.f) * (1 - sb.f), sa.f * (1 - sb.f), (1 - sa.f) * sb.f, sa.f * sb.f};
      // d weights / d fa and / d fb.
      const double dwa[4] = {-(1 - sb.f), 1 - sb.f, -sb.f, sb.f};
      const double dwb[4] = {-(1 - sa.f), -sa.f, 1 - sa.f, sa.f};
      const size_t tex[4] = {static_cast<size_t>(sb.i0) * R + sa.i0, static_cast<size_t>(sb.i0) * R + sa.i0 + 1,
                             static_cast<size_t>(sb.i0 + 1) * R + sa.i0,
                             static_cast<size_t>(sb.i0 + 1) * R + sa.i0 + 1};
      double ga = 0, gb = 0;
      for (int c = 0; c < C; ++c) {
        const double v = v_feats[g * 3 * C + p * C + c];
        for (int k = 0; k < 4; ++k) {
          const size_t idx = ((static_cast<size_t>(p) * R * R) + tex[k]) * C + c;
          v_planes[idx] += wts[k] * v;
          ga += dwa[k] * planes[idx] * v;
          gb += dwb[k] * planes[idx] * v;
        }
      }
      v_points[g * 3 + a] += ga * sa.dpdx;
      v_points[g * 3 + b] += gb * sb.dpdx;
    }
}

double gelu(double z) {
  const double k = std::sqrt(2.0 / M_PI);
  return 0.5 * z * (1.0 + std::tanh(k * (z + 0.044715 * z * z * z)));
}

double gelu_grad(double z) {
  const double k = std::sqrt(2.0 / M_PI);
  const double t = std::tanh(k * (z + 0.044715 * z * z * z));
  return 0.5 * (1.0 + t) + 0.5 * z * (1.0 - t * t) * k * (1.0 + 3.0 * 0.044715 * z * z);
}

std::vector<double> dense_forward(const std::vector<double>& x, int n, int in, int out, const std::vector<double>& W,
                                  const std::vector<double>& b, bool act) {
  std::vector<double> y(static_cast<size_t>(n) * out);
  for (int g = 0; g < n; ++g)
    for (int o = 0; o < out; ++o) {
      double z = b[o];
      for (int i = 0; i < in; ++i) z += W[static_cast<size_t>(o) * in + i] * x[static_cast<size_t>(g) * in + i];
      y[static_cast<size_t>(g) * out + o] = act ? gelu(z) : z;
    }
  return y;
}

void dense_vjp(const std::vector<double>& x, int n, int in, int out, const std::vector<double>& W,
               const std::vector<double>& b, bool act, const std::vector<double>& v_y, std::vector<double>& v_x,
               std::vector<double>& v_W, std::vector<double>& v_b) {
  v_x.resize(static_cast<size_t>(n) * in, 0.0);
  v_W.resize(static_cast<size_t>(out) * in, 0.0);
  v_b.resize(out, 0.0);
  for (int g = 0; g < n; ++g)
    for (int o = 0; o < out; ++o) {
      double z = b[o];
      for (int i = 0; i < in; ++i) z += W[static_cast<size_t>(o) * in + i] * x[static_cast<size_t>(g) * in + i];
      const double vz = v_y[static_cast<size_t>(g) * out + o] * (act ? gelu_grad(z) : 1.0);
      v_b[o] += vz;
      for (int i = 0; i < in; ++i) {
        v_W[static_cast<size_t>(o) * in + i] += vz * x[static_cast<size_t>(g) * in + i];
        v_x[static_cast<size_t>(g) * in + i] += vz * W[static_cast<size_t>(o) * in + i];
      }
    }
}

Eigen::Vector4d quat_mul(const Eigen::Vector4d& a, const Eigen::Vector4d& b) {
  return {a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3], a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
          a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1], a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0]};
}

PoseOutput pose_forward(int K, const std::vector<double>& A, const std::vector<double>& Q, double scale,
                        const std::vector<double>& x, const std::vector<double>& q, const std::vector<double>& scales,
                        const std::vector<double>& w) {
  const size_t n = x.size() / 3;
  PoseOutput o;
  o.means.resize(n * 3);
  o.quats.resize(n * 4);
  o.scales.resize(n * 3);
  for (size_t g = 0; g < n; ++g) {
    double T[12] = {};
    Eigen::Vector4d qb = Eigen::Vector4d::Zero();
    for (int k = 0; k < K; ++k) {
      const double wk = w[g * K + k];
      for (int e = 0; e < 12; ++e) T[e] += wk * A[k * 12 + e];
      qb += wk * qv(Q, k * 4);
    }
    for (int r = 0; r < 3; ++r)
      o.means[g * 3 + r] =
          T[4 * r] * x[g * 3] + T[4 * r + 1] * x[g * 3 + 1] + T[4 * r + 2] * x[g * 3 + 2] + T[4 * r + 3];
    const Eigen::Vector4d qo = quat_mul(qb, qv(q, g * 4));
    for (int c = 0; c < 4; ++c) o.quats[g * 4 + c] = qo[c];
    for (int c = 0; c < 3; ++c) o.scales[g * 3 + c] = scale * scales[g * 3 + c];
  }
  return o;
}

PoseGrads pose_vjp(int K, const std::vector<double>& A, const std::vector<double>& Q, double scale,
                   const std::vector<double>& x, const std::vector<double>& q, const std::vector<double>& scales,
                   const std::vector<double>& w, const std::vector<double>& v_means, const std::vector<double>& v_quats,
                   const std::vector<double>& v_scales) {
  const size_t n = x.size() / 3;
  (void)scales;  // scale_out is linear in scale_in: its gradient does not need the values
  PoseGrads G;
  G.x.assign(n * 3, 0.0);
  G.q.assign(n * 4, 0.0);
  G.scales.assign(n * 3, 0.0);
  G.w.assign(n * K, 0.0);
  G.A.assign(K * 12, 0.0);
  G.Q.assign(K * 4, 0.0);
  for (size_t g = 0; g < n; ++g) {
    double T[12] = {};
    Eigen::Vector4d qb = Eigen::Vector4d::Zero();
    for (int k = 0; k < K; ++k) {
      const double wk = w[g * K + k];
      for (int e = 0; e < 12; ++e) T[e] += wk * A[k * 12 + e];
      qb += wk * qv(Q, k * 4);
    }
    const double xh[4] = {x[g * 3], x[g * 3 + 1], x[g * 3 + 2], 1.0};
    double vT[12];
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 4; ++c) vT[4 * r + c] = v_means[g * 3 + r] * xh[c];
    for (int c = 0; c < 3; ++c)
      for (int r = 0; r < 3; ++r) G.x[g * 3 + c] += T[4 * r + c] * v_means[g * 3 + r];
    // d(a ⊗ b): v_a = v ⊗ b̄, v_b = ā ⊗ v (the product matrices' transposes are those of the conjugates).
    const Eigen::Vector4d vq = qv(v_quats, g * 4), qg = qv(q, g * 4);
    const Eigen::Vector4d vqb = quat_mul(vq, conj(qg)), vqg = quat_mul(conj(qb), vq);
    for (int c = 0; c < 4; ++c) G.q[g * 4 + c] += vqg[c];
    for (int c = 0; c < 3; ++c) G.scales[g * 3 + c] += scale * v_scales[g * 3 + c];
    for (int k = 0; k < K; ++k) {
      const double wk = w[g * K + k];
      double d = 0;
      for (int e = 0; e < 12; ++e) {
        d += vT[e] * A[k * 12 + e];
        G.A[k * 12 + e] += wk * vT[e];
      }
      d += vqb.dot(qv(Q, k * 4));
      for (int c = 0; c < 4; ++c) G.Q[k * 4 + c] += wk * vqb[c];
      G.w[g * K + k] += d;
    }
  }
  return G;
}

std::vector<double> sigmoid_forward(const std::vector<double>& raw) {
  std::vector<double> o(raw.size());
  for (size_t i = 0; i < raw.size(); ++i) o[i] = 1.0 / (1.0 + std::exp(-raw[i]));
  return o;
}

void sigmoid_vjp(const std::vector<double>& raw, const std::vector<double>& v_out, std::vector<double>& v_raw) {
  v_raw.resize(raw.size(), 0.0);
  for (size_t i = 0; i < raw.size(); ++i) {
    const double s = 1.0 / (1.0 + std::exp(-raw[i]));
    v_raw[i] += v_out[i] * s * (1 - s);
  }
}

std::vector<double> softmax_forward(int n, int K, const std::vector<double>& raw, const std::vector<double>& prior,
                                    double tau) {
  std::vector<double> o(static_cast<size_t>(n) * K);
  for (int g = 0; g < n; ++g) {
    double m = -1e300;
    for (int k = 0; k < K; ++k) m = std::max(m, (prior[g * K + k] + raw[g * K + k]) / tau);
    double sum = 0;
    for (int k = 0; k < K; ++k) sum += o[g * K + k] = std::exp((prior[g * K + k] + raw[g * K + k]) / tau - m);
    for (int k = 0; k < K; ++k) o[g * K + k] /= sum;
  }
  return o;
}

void softmax_vjp(int n, int K, const std::vector<double>& raw, const std::vector<double>& prior, double tau,
                 const std::vector<double>& v_out, std::vector<double>& v_raw) {
  const auto w = softmax_forward(n, K, raw, prior, tau);
  v_raw.resize(static_cast<size_t>(n) * K, 0.0);
  for (int g = 0; g < n; ++g) {
    double dot = 0;
    for (int k = 0; k < K; ++k) dot += w[g * K + k] * v_out[g * K + k];
    for (int k = 0; k < K; ++k) v_raw[g * K + k] += w[g * K + k] * (v_out[g * K + k] - dot) / tau;
  }
}

void explicit_forward(const std::vector<double>& s0, const std::vector<double>& ls, const std::vector<double>& logit,
                      std::vector<double>& s, std::vector<double>& o) {
  const size_t n = ls.size();
  s.assign(n * 3, 0.0);
  o.assign(n, 0.0);
  for (size_t g = 0; g < n; ++g) {
    for (int c = 0; c < 3; ++c) s[g * 3 + c] = s0[g * 3 + c] * std::exp(ls[g]);
    o[g] = 1.0 / (1.0 + std::exp(-logit[g]));
  }
}

void explicit_vjp(const std::vector<double>& s0, const std::vector<double>& ls, const std::vector<double>& logit,
                  const std::vector<double>& v_s, const std::vector<double>& v_o, std::vector<double>& v_ls,
                  std::vector<double>& v_logit) {
  const size_t n = ls.size();
  v_ls.assign(n, 0.0);
  v_logit.assign(n, 0.0);
  for (size_t g = 0; g < n; ++g) {
    for (int c = 0; c < 3; ++c) v_ls[g] += v_s[g * 3 + c] * s0[g * 3 + c] * std::exp(ls[g]);
    const double o = 1.0 / (1.0 + std::exp(-logit[g]));
    v_logit[g] = v_o[g] * o * (1 - o);
  }
}

}  // namespace handsplat::ref
