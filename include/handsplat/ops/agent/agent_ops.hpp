// Device operations of a Gaussian agent: triplane sampling (kernels/agent/triplane.cl), dense layers
// with GELU (kernels/agent/mlp.cl) and LBS / rigid posing (kernels/agent/pose.cl), each with its
// backward. All reductions are deterministic (sorted gathers and chunk partials, no float atomics).
// Partners: host/ops/agent/agent_ops.cpp, host/ref/agent/agent_ref.cpp (reference), tests/ops/test_agent_*.cpp.
#pragma once

#include <array>

#include "handsplat/cl/buffer.hpp"
#include "handsplat/ops/sort/radix_sort.hpp"

namespace handsplat::ops {

// Gaussians in the MLP layout are feature-major, [features, n_pad] with n_pad = padded_count(n).
inline size_t padded_count(size_t n) { return ocl::round_up(n, 16); }

// Bilinear triplane sampling; conventions in include/handsplat/ref/agent/agent_ref.hpp (TriplaneShape).
class TriplaneSampler {
 public:
  TriplaneSampler(ocl::Context& ctx, int resolution, int channels, const std::array<float, 3>& lo,
                  const std::array<float, 3>& hi);
  int resolution() const { return R_; }
  int channels() const { return C_; }
  size_t plane_floats() const { return 3ull * R_ * R_ * C_; }

  // feats [3C, n_pad] (pad lanes zero) from planes [3, R, R, C] at points [n, 3]. Enqueued.
  void forward(ocl::Queue& q, const ocl::DeviceBuffer<float>& planes, const ocl::DeviceBuffer<float>& points, size_t n,
               ocl::DeviceBuffer<float>& feats);
  // Overwrites v_planes [3, R, R, C] and v_points [n, 3] given v_feats [3C, n_pad]. Enqueued.
  void backward(ocl::Queue& q, const ocl::DeviceBuffer<float>& planes, const ocl::DeviceBuffer<float>& points, size_t n,
                const ocl::DeviceBuffer<float>& v_feats, ocl::DeviceBuffer<float>& v_planes,
                ocl::DeviceBuffer<float>& v_points);

 private:
  ocl::Context& ctx_;
  int R_, C_;
  RadixSort sort_;
  ocl::Kernel sample_, backward_points_, ranges_, gather_;
  ocl::DeviceBuffer<float> box_;      // [6]: lo per axis, then (R - 1) / (hi - lo) per axis
  ocl::DeviceBuffer<float> weights_;  // [n * 12] bilinear weight of each (Gaussian, plane, corner) pair
  // [n * 12] each: the pairs' texel keys and Gaussian ids, sorted by texel (scratch_*: the sort's buffers)
  ocl::DeviceBuffer<cl_uint> keys_, vals_, scratch_k_, scratch_v_;
  ocl::DeviceBuffer<cl_uint> ranges_buf_;  // [3 R R, 2] first and end pair of each texel after the sort
};

// y = act(W x + b) for Gaussians in the feature-major layout; W [out, in], b [out].
class Dense {
 public:
  static constexpr cl_uint kChunkBlocks = 64;  // 1024 Gaussians per weight-gradient partial

  Dense(ocl::Context& ctx, int in, int out, bool gelu);
  int in() const { return in_; }
  int out() const { return out_; }
  bool gelu() const { return gelu_; }
  // x [in, n_pad] -> y [out, n_pad]; keeps the pre-activation in z [out, n_pad] (may alias y if !gelu).
  void forward(ocl::Queue& q, const ocl::DeviceBuffer<float>& x, const ocl::DeviceBuffer<float>& W,
               const ocl::DeviceBuffer<float>& b, size_t n_pad, ocl::DeviceBuffer<float>& z,
               ocl::DeviceBuffer<float>& y);
  // Overwrites v_x [in, n_pad] (skipped when null), v_W, v_b given v_y [out, n_pad] (pad lanes must be 0).
  void backward(ocl::Queue& q, const ocl::DeviceBuffer<float>& x, const ocl::DeviceBuffer<float>& W,
                const ocl::DeviceBuffer<float>& z, const ocl::DeviceBuffer<float>& v_y, size_t n_pad,
                ocl::DeviceBuffer<float>* v_x, ocl::DeviceBuffer<float>& v_W, ocl::DeviceBuffer<float>& v_b);
  // Floating-point operations of forward / backward for n Gaussians (2 per multiply-add).
  double forward_flops(size_t n) const { return 2.0 * static_cast<double>(n) * in_ * out_; }
  double backward_flops(size_t n) const { return 4.0 * static_cast<double>(n) * in_ * out_; }

 private:
  ocl::Context& ctx_;
  int in_, out_;
  bool gelu_;
  ocl::Kernel forward_, grad_z_, backward_x_, partials_, sum_;
  ocl::DeviceBuffer<float> v_z_;          // [out, n_pad] dL/d(pre-activation)
  ocl::DeviceBuffer<float> partial_buf_;  // [chunks, out, in + 1] per-chunk dL/dW rows and dL/db
};

// Posing by K blended transforms (hands: K = 16, LBS; objects: K = 1, rigid). A [K, 12] 3x4 row-major,
// Q [K, 4] the sign-aligned quaternions of their rotations (models::joint_quats), scale multiplies scales.
struct PoseGradBuffers {
  ocl::DeviceBuffer<float> x, q, scales, w;  // [n, 3], [n, 4], [n, 3], [n, K]
  std::vector<float> A, Q;                   // [K, 12], [K, 4], on the host for the chain to (Φ, θ, β, Γ)
};

class Pose {
 public:
  static constexpr cl_uint kChunk = 1024;  // Gaussians per joint-gradient partial

  explicit Pose(ocl::Context& ctx);
  void forward(ocl::Queue& q, int K, const std::vector<float>& A, const std::vector<float>& Q, float scale,
               const ocl::DeviceBuffer<float>& x, const ocl::DeviceBuffer<float>& quat,
               const ocl::DeviceBuffer<float>& scales, const ocl::DeviceBuffer<float>& w, size_t n,
               ocl::DeviceBuffer<float>& means_out, ocl::DeviceBuffer<float>& quats_out,
               ocl::DeviceBuffer<float>& scales_out);
  // Needs the A, Q last given to forward. Blocks (reads the per-joint gradients back).
  void backward(ocl::Queue& q, int K, float scale, const ocl::DeviceBuffer<float>& x,
                const ocl::DeviceBuffer<float>& quat, const ocl::DeviceBuffer<float>& w, size_t n,
                const ocl::DeviceBuffer<float>& v_means, const ocl::DeviceBuffer<float>& v_quats,
                const ocl::DeviceBuffer<float>& v_scales, PoseGradBuffers& grads);

 private:
  void upload(ocl::Queue& q, int K, const std::vector<float>& A, const std::vector<float>& Q);
  ocl::Context& ctx_;
  ocl::Kernel forward_, backward_, partials_, sum_;
  ocl::DeviceBuffer<float> A_, Q_;        // [K, 12], [K, 4] as last given to forward
  ocl::DeviceBuffer<float> v_T_;          // [n, 16] per Gaussian dL/d(blended 3x4 transform, quaternion)
  ocl::DeviceBuffer<float> partial_buf_;  // [chunks, K, 16] per-chunk sums of w_gk v_T_g
  ocl::DeviceBuffer<float> joint_grads_;  // [K, 16] dL/dA_k (12) and dL/dQ_k (4)
};

// Head activations (kernels/agent/heads.cl): feature-major raw [F, n_pad] -> rows [n, F]; backward writes
// v_raw [F, n_pad] with zero pad lanes. Colour: sigmoid. LBS: softmax((prior + raw) / τ), prior [n, K].
class Heads {
 public:
  explicit Heads(ocl::Context& ctx);
  void sigmoid(ocl::Queue& q, const ocl::DeviceBuffer<float>& raw, size_t n, int F, ocl::DeviceBuffer<float>& out);
  void sigmoid_backward(ocl::Queue& q, const ocl::DeviceBuffer<float>& raw, size_t n, int F,
                        const ocl::DeviceBuffer<float>& v_out, ocl::DeviceBuffer<float>& v_raw);
  void softmax(ocl::Queue& q, const ocl::DeviceBuffer<float>& raw, const ocl::DeviceBuffer<float>& prior, size_t n,
               int K, float tau, ocl::DeviceBuffer<float>& out);
  void softmax_backward(ocl::Queue& q, const ocl::DeviceBuffer<float>& raw, const ocl::DeviceBuffer<float>& prior,
                        size_t n, int K, float tau, const ocl::DeviceBuffer<float>& v_out,
                        ocl::DeviceBuffer<float>& v_raw);
  // Geometry (paper mode): raw [10, n_pad] = (δq, δs, δx) -> q = q0 + δq, s = s0 exp(δs), x = μ + δx.
  void geometry(ocl::Queue& q, const ocl::DeviceBuffer<float>& raw, const ocl::DeviceBuffer<float>& mu,
                const ocl::DeviceBuffer<float>& q0, const ocl::DeviceBuffer<float>& s0, size_t n,
                ocl::DeviceBuffer<float>& x, ocl::DeviceBuffer<float>& quats, ocl::DeviceBuffer<float>& scales);
  // v_raw [10, n_pad] from dL/dx, dL/dq, dL/ds (dL/dμ = dL/dx is the caller's).
  void geometry_backward(ocl::Queue& q, const ocl::DeviceBuffer<float>& raw, const ocl::DeviceBuffer<float>& s0,
                         size_t n, const ocl::DeviceBuffer<float>& v_x, const ocl::DeviceBuffer<float>& v_q,
                         const ocl::DeviceBuffer<float>& v_s, ocl::DeviceBuffer<float>& v_raw);
  // Explicit per-Gaussian parameters (rows): s = s0 exp(ℓ) on every axis, opacity = sigmoid(logit);
  // s0 [n, 3], ls [n], logit [n] -> scales [n, 3], opacity [n].
  void explicit_gaussians(ocl::Queue& q, const ocl::DeviceBuffer<float>& s0, const ocl::DeviceBuffer<float>& ls,
                          const ocl::DeviceBuffer<float>& logit, size_t n, ocl::DeviceBuffer<float>& scales,
                          ocl::DeviceBuffer<float>& opacity);
  // v_ls [n], v_logit [n] from dL/dscales [n, 3] and dL/dopacity [n].
  void explicit_gaussians_backward(ocl::Queue& q, const ocl::DeviceBuffer<float>& s0,
                                   const ocl::DeviceBuffer<float>& ls, const ocl::DeviceBuffer<float>& logit, size_t n,
                                   const ocl::DeviceBuffer<float>& v_s, const ocl::DeviceBuffer<float>& v_o,
                                   ocl::DeviceBuffer<float>& v_ls, ocl::DeviceBuffer<float>& v_logit);

 private:
  ocl::Context& ctx_;
  ocl::Kernel sigmoid_, sigmoid_bwd_, softmax_, softmax_bwd_, geometry_, geometry_bwd_, explicit_, explicit_bwd_;
};

}  // namespace handsplat::ops
