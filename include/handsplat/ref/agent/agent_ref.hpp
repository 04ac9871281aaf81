// Double-precision references of the Gaussian-agent kernels (kernels/agent/*.cl): triplane bilinear
// sampling, one dense layer with optional GELU (tanh form), the output heads and LBS / rigid posing,
// each with its vector-Jacobian product. Partners: host/ref/agent/agent_ref.cpp, host/ops/agent/
// (device wrappers), tests/ref/test_agent_reference.cpp (finite differences), tests/ops/test_agent_*.cpp.
#pragma once

#include <Eigen/Core>
#include <array>
#include <vector>

namespace handsplat::ref {

// ---- Triplane ------------------------------------------------------------------------------------
// Planes [3, R, R, C] (plane, row, column, channel): plane 0 = xy, 1 = xz, 2 = yz; the first axis of
// the pair picks the column, the second the row. A point maps to u = (x - lo) / (hi - lo) per axis and
// to the texel coordinate p = u (R - 1) (align_corners style: texel 0 sits on lo, texel R-1 on hi),
// clamped to [0, R-1]; outside the box the sample is the border value and its position gradient 0.
struct TriplaneShape {
  int resolution = 256;  // R >= 2
  int channels = 32;     // C >= 1
  std::array<double, 3> lo{-1, -1, -1}, hi{1, 1, 1};
  int features() const { return 3 * channels; }
  size_t plane_floats() const { return 3ull * resolution * resolution * channels; }
};

// feats [n, 3C] (per point: plane 0's C channels, then plane 1's, then plane 2's).
std::vector<double> triplane_sample(const TriplaneShape& s, const std::vector<double>& planes,
                                    const std::vector<double>& points);
// Adds dL/dplanes and dL/dpoints given v_feats [n, 3C].
void triplane_sample_vjp(const TriplaneShape& s, const std::vector<double>& planes, const std::vector<double>& points,
                         const std::vector<double>& v_feats, std::vector<double>& v_planes,
                         std::vector<double>& v_points);

// ---- Dense layer ---------------------------------------------------------------------------------
// GELU, tanh form: 0.5 z (1 + tanh(√(2/π) (z + 0.044715 z³))).
double gelu(double z);
double gelu_grad(double z);
// y [n, out] = act(x [n, in] · Wᵀ + b), W [out, in], b [out]; act = GELU when gelu, else identity.
std::vector<double> dense_forward(const std::vector<double>& x, int n, int in, int out, const std::vector<double>& W,
                                  const std::vector<double>& b, bool gelu);
// Adds into v_x [n, in], v_W [out, in], v_b [out] given v_y [n, out].
void dense_vjp(const std::vector<double>& x, int n, int in, int out, const std::vector<double>& W,
               const std::vector<double>& b, bool gelu, const std::vector<double>& v_y, std::vector<double>& v_x,
               std::vector<double>& v_W, std::vector<double>& v_b);

// ---- Posing --------------------------------------------------------------------------------------
// Per Gaussian g with canonical centre x_g, rotation q_g (w, x, y, z) and weights w_gk over K joints:
//   T_g = Σ_k w_gk A_k (3x4),  mean_g = T_g [x_g; 1],  quat_g = (Σ_k w_gk Q_k) ⊗ q_g,  scale_g = s · scale_in_g.
// A [K, 12] row-major 3x4, Q [K, 4] the unit quaternions of A_k's rotation (sign-aligned by the caller,
// see models::joint_quats). Objects use K = 1, A_0 = [s R(Φ) | Γ]. quats are not normalised here.
struct PoseOutput {
  std::vector<double> means, quats, scales;  // [n, 3], [n, 4], [n, 3]
};
PoseOutput pose_forward(int K, const std::vector<double>& A, const std::vector<double>& Q, double scale,
                        const std::vector<double>& x, const std::vector<double>& q, const std::vector<double>& scales,
                        const std::vector<double>& w);
struct PoseGrads {
  std::vector<double> x, q, scales, w;  // [n, 3], [n, 4], [n, 3], [n, K]
  std::vector<double> A, Q;             // [K, 12], [K, 4]
};
// Gradients given dL/dmeans, dL/dquats, dL/dscales (all adding into zero-initialised PoseGrads).
PoseGrads pose_vjp(int K, const std::vector<double>& A, const std::vector<double>& Q, double scale,
                   const std::vector<double>& x, const std::vector<double>& q, const std::vector<double>& scales,
                   const std::vector<double>& w, const std::vector<double>& v_means, const std::vector<double>& v_quats,
                   const std::vector<double>& v_scales);

// Hamilton product a ⊗ b, (w, x, y, z).
Eigen::Vector4d quat_mul(const Eigen::Vector4d& a, const Eigen::Vector4d& b);

// ---- Heads ---------------------------------------------------------------------------------------
// Applies the head activations: colour = sigmoid(raw), LBS weights = softmax((prior + raw) / τ) where
// prior is per Gaussian [n, K] (τ log of the initial weights, so raw = 0 gives them back).
std::vector<double> sigmoid_forward(const std::vector<double>& raw);
void sigmoid_vjp(const std::vector<double>& raw, const std::vector<double>& v_out, std::vector<double>& v_raw);
std::vector<double> softmax_forward(int n, int K, const std::vector<double>& raw, const std::vector<double>& prior,
                                    double tau);
void softmax_vjp(int n, int K, const std::vector<double>& raw, const std::vector<double>& prior, double tau,
                 const std::vector<double>& v_out, std::vector<double>& v_raw);
// Explicit per-Gaussian scale and opacity: s = s0 · exp(ℓ) on all three axes, o = sigmoid(logit).
void explicit_forward(const std::vector<double>& s0, const std::vector<double>& ls, const std::vector<double>& logit,
                      std::vector<double>& s, std::vector<double>& o);
void explicit_vjp(const std::vector<double>& s0, const std::vector<double>& ls, const std::vector<double>& logit,
                  const std::vector<double>& v_s, const std::vector<double>& v_o, std::vector<double>& v_ls,
                  std::vector<double>& v_logit);

}  // namespace handsplat::ref
