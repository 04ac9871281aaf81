// Host wrappers of kernels/agent/{triplane,mlp,pose}.cl: validate sizes, size scratch buffers, sequence
// the launches (triplane backward: emit pairs, radix sort by texel, ranges, gather). Partners:
// include/handsplat/ops/agent/agent_ops.hpp, tests/ops/test_agent_*.cpp, bench/bench_agent.cpp.
#include "handsplat/ops/agent/agent_ops.hpp"

#include <fmt/format.h>

#include <bit>
#include <stdexcept>

namespace handsplat::ops {
namespace {

constexpr size_t kGroup = 64;

void need(size_t have, size_t want, const char* what) {
  if (have < want)
    throw std::invalid_argument(fmt::format("{} holds {} floats, expected at least {}", what, have, want));
}

}  // namespace

TriplaneSampler::TriplaneSampler(ocl::Context& ctx, int resolution, int channels, const std::array<float, 3>& lo,
                                 const std::array<float, 3>& hi)
    : ctx_(ctx), R_(resolution), C_(channels), sort_(ctx) {
  if (R_ < 2 || R_ > 2048)
    throw std::invalid_argument(fmt::format("TriplaneSampler: resolution {}, expected 2..2048", R_));
  if (C_ < 1 || C_ > 256) throw std::invalid_argument(fmt::format("TriplaneSampler: channels {}, expected 1..256", C_));
  std::vector<float> box(6);
  for (int a = 0; a < 3; ++a) {
    if (!(hi[a] > lo[a]))
      throw std::invalid_argument(
          fmt::format("TriplaneSampler: box axis {} is [{}, {}], expected lo < hi", a, lo[a], hi[a]));
    box[a] = lo[a];
    box[3 + a] = static_cast<float>(R_ - 1) / (hi[a] - lo[a]);
  }
  auto q = ctx.make_queue();
  box_ = ocl::DeviceBuffer<float>(ctx, q, std::span<const float>(box));
  const auto prog = ctx.program("agent/triplane.cl");
  sample_ = ocl::Kernel(prog, "triplane_sample");
  backward_points_ = ocl::Kernel(prog, "triplane_backward_points");
  ranges_ = ocl::Kernel(prog, "texel_ranges");
  gather_ = ocl::Kernel(prog, "triplane_gather");
}

void TriplaneSampler::forward(ocl::Queue& q, const ocl::DeviceBuffer<float>& planes,
                              const ocl::DeviceBuffer<float>& points, size_t n, ocl::DeviceBuffer<float>& feats) {
  need(planes.size(), plane_floats(), "TriplaneSampler::forward: planes");
  need(points.size(), n * 3, "TriplaneSampler::forward: points");
  const size_t n_pad = padded_count(n);
  feats.resize(ctx_, n_pad * 3 * C_);
  sample_.args(static_cast<cl_uint>(n), static_cast<cl_uint>(n_pad), R_, C_, box_.get(), planes.get(), points.get(),
               feats.get());
  q.launch(sample_, cl::NDRange(ocl::round_up(n_pad, kGroup)), cl::NDRange(kGroup));
}

void TriplaneSampler::backward(ocl::Queue& q, const ocl::DeviceBuffer<float>& planes,
                               const ocl::DeviceBuffer<float>& points, size_t n,
                               const ocl::DeviceBuffer<float>& v_feats, ocl::DeviceBuffer<float>& v_planes,
                               ocl::DeviceBuffer<float>& v_points) {
  const size_t n_pad = padded_count(n);
  need(planes.size(), plane_floats(), "TriplaneSampler::backward: planes");
  need(points.size(), n * 3, "TriplaneSampler::backward: points");
  need(v_feats.size(), n_pad * 3 * C_, "TriplaneSampler::backward: v_feats");
  const size_t pairs = n * 12, texels = 3ull * R_ * R_;
  v_planes.resize(ctx_, plane_floats());
  v_points.resize(ctx_, n * 3);
  for (auto* b : {&keys_, &vals_, &scratch_k_, &scratch_v_}) b->resize(ctx_, pairs);
  weights_.resize(ctx_, pairs);
  ranges_buf_.resize(ctx_, texels * 2);
  ranges_buf_.fill(q, 0u);
  if (n == 0) {
    v_planes.fill(q, 0.f);
    return;
  }
  backward_points_.args(static_cast<cl_uint>(n), static_cast<cl_uint>(n_pad), R_, C_, box_.get(), planes.get(),
                        points.get(), v_feats.get(), v_points.get(), keys_.get(), vals_.get(), weights_.get());
  q.launch(backward_points_, cl::NDRange(ocl::round_up(n, kGroup)), cl::NDRange(kGroup));
  // Stable sort by texel: each run keeps Gaussian order, so the gather's sums are reproducible.
  sort_.sort(q, keys_, vals_, scratch_k_, scratch_v_, pairs, static_cast<int>(std::bit_width(texels - 1)));
  ranges_.args(static_cast<cl_uint>(pairs), keys_.get(), ranges_buf_.get());
  q.launch(ranges_, cl::NDRange(ocl::round_up(pairs, kGroup)), cl::NDRange(kGroup));
  gather_.args(static_cast<cl_uint>(texels), static_cast<cl_uint>(n_pad), R_, C_, ranges_buf_.get(), vals_.get(),
               weights_.get(), v_feats.get(), v_planes.get());
  q.launch(gather_, cl::NDRange(C_, ocl::round_up(texels, kGroup)), cl::NDRange(1, kGroup));
}

Dense::Dense(ocl::Context& ctx, int in, int out, bool gelu) : ctx_(ctx), in_(in), out_(out), gelu_(gelu) {
  if (in < 1 || out < 1 || out > 1024 || in > 1024)
    throw std::invalid_argument(fmt::format("Dense: {} -> {}, expected 1..1024 inputs and 1..1024 outputs", in, out));
  const auto prog = ctx.program("agent/mlp.cl");
  forward_ = ocl::Kernel(prog, "dense_forward");
  grad_z_ = ocl::Kernel(prog, "dense_grad_z");
  backward_x_ = ocl::Kernel(prog, "dense_backward_x");
  partials_ = ocl::Kernel(prog, "dense_weight_partials");
  sum_ = ocl::Kernel(prog, "dense_sum_partials");
}

void Dense::forward(ocl::Queue& q, const ocl::DeviceBuffer<float>& x, const ocl::DeviceBuffer<float>& W,
                    const ocl::DeviceBuffer<float>& b, size_t n_pad, ocl::DeviceBuffer<float>& z,
                    ocl::DeviceBuffer<float>& y) {
  if (n_pad % 16) throw std::invalid_argument(fmt::format("Dense::forward: n_pad {} is not a multiple of 16", n_pad));
  need(x.size(), n_pad * in_, "Dense::forward: x");
  need(W.size(), static_cast<size_t>(in_) * out_, "Dense::forward: W");
  need(b.size(), out_, "Dense::forward: b");
  z.resize(ctx_, n_pad * out_);
  y.resize(ctx_, n_pad * out_);
  forward_.args(static_cast<cl_uint>(n_pad), in_, out_, gelu_ ? 1 : 0, x.get(), W.get(), b.get(), z.get(), y.get());
  // One work-group = all outputs of one block of 16 Gaussians: the block's inputs stay in cache.
  q.launch(forward_, cl::NDRange(out_, n_pad / 16), cl::NDRange(out_, 1));
}

void Dense::backward(ocl::Queue& q, const ocl::DeviceBuffer<float>& x, const ocl::DeviceBuffer<float>& W,
                     const ocl::DeviceBuffer<float>& z, const ocl::DeviceBuffer<float>& v_y, size_t n_pad,
                     ocl::DeviceBuffer<float>* v_x, ocl::DeviceBuffer<float>& v_W, ocl::DeviceBuffer<float>& v_b) {
  if (n_pad % 16) throw std::invalid_argument(fmt::format("Dense::backward: n_pad {} is not a multiple of 16", n_pad));
  need(x.size(), n_pad * in_, "Dense::backward: x");
  need(z.size(), n_pad * out_, "Dense::backward: z");
  need(v_y.size(), n_pad * out_, "Dense::backward: v_y");
  v_W.resize(ctx_, static_cast<size_t>(in_) * out_);
  v_b.resize(ctx_, out_);
  if (n_pad == 0) {
    v_W.fill(q, 0.f);
    v_b.fill(q, 0.f);
    return;
  }
  v_z_.resize(ctx_, n_pad * out_);
  const size_t vecs = n_pad * out_ / 16;
  grad_z_.args(static_cast<cl_uint>(n_pad), out_, gelu_ ? 1 : 0, z.get(), v_y.get(), v_z_.get());
  q.launch(grad_z_, cl::NDRange(ocl::round_up(vecs, kGroup)), cl::NDRange(kGroup));
  if (v_x) {
    v_x->resize(ctx_, n_pad * in_);
    backward_x_.args(static_cast<cl_uint>(n_pad), in_, out_, v_z_.get(), W.get(), v_x->get());
    q.launch(backward_x_, cl::NDRange(in_, n_pad / 16), cl::NDRange(in_, 1));
  }
  const size_t blocks = n_pad / 16;
  const size_t chunks = (blocks + kChunkBlocks - 1) / kChunkBlocks;
  partial_buf_.resize(ctx_, chunks * out_ * (in_ + 1));
  partials_.args(static_cast<cl_uint>(n_pad), in_, out_, kChunkBlocks, v_z_.get(), x.get(), partial_buf_.get());
  q.launch(partials_, cl::NDRange(ocl::round_up((in_ + 1 + 3) / 4, 8), (out_ + 3) / 4, chunks), cl::NDRange(8, 1, 1));
  sum_.args(in_, out_, static_cast<cl_uint>(chunks), partial_buf_.get(), v_W.get(), v_b.get());
  q.launch(sum_, cl::NDRange(ocl::round_up(static_cast<size_t>(out_) * (in_ + 1), kGroup)), cl::NDRange(kGroup));
}

Pose::Pose(ocl::Context& ctx) : ctx_(ctx) {
  const auto prog = ctx.program("agent/pose.cl");
  forward_ = ocl::Kernel(prog, "pose_forward");
  backward_ = ocl::Kernel(prog, "pose_backward");
  partials_ = ocl::Kernel(prog, "pose_joint_partials");
  sum_ = ocl::Kernel(prog, "sum_chunks");
}

void Pose::upload(ocl::Queue& q, int K, const std::vector<float>& A, const std::vector<float>& Q) {
  if (K < 1 || K > 64) throw std::invalid_argument(fmt::format("Pose: K = {}, expected 1..64 joints", K));
  if (A.size() != static_cast<size_t>(K) * 12)
    throw std::invalid_argument(fmt::format("Pose: A has {} floats, expected K*12 = {}", A.size(), K * 12));
  if (Q.size() != static_cast<size_t>(K) * 4)
    throw std::invalid_argument(fmt::format("Pose: Q has {} floats, expected K*4 = {}", Q.size(), K * 4));
  A_.resize(ctx_, A.size());
  Q_.resize(ctx_, Q.size());
  A_.write(q, A);
  Q_.write(q, Q);
}

void Pose::forward(ocl::Queue& q, int K, const std::vector<float>& A, const std::vector<float>& Q, float scale,
                   const ocl::DeviceBuffer<float>& x, const ocl::DeviceBuffer<float>& quat,
                   const ocl::DeviceBuffer<float>& scales, const ocl::DeviceBuffer<float>& w, size_t n,
                   ocl::DeviceBuffer<float>& means_out, ocl::DeviceBuffer<float>& quats_out,
                   ocl::DeviceBuffer<float>& scales_out) {
  upload(q, K, A, Q);
  need(x.size(), n * 3, "Pose::forward: x");
  need(quat.size(), n * 4, "Pose::forward: quats");
  need(scales.size(), n * 3, "Pose::forward: scales");
  need(w.size(), n * K, "Pose::forward: weights");
  means_out.resize(ctx_, n * 3);
  quats_out.resize(ctx_, n * 4);
  scales_out.resize(ctx_, n * 3);
  forward_.args(static_cast<cl_uint>(n), K, scale, A_.get(), Q_.get(), x.get(), quat.get(), scales.get(), w.get(),
                means_out.get(), quats_out.get(), scales_out.get());
  q.launch(forward_, cl::NDRange(ocl::round_up(n, kGroup)), cl::NDRange(kGroup));
}

void Pose::backward(ocl::Queue& q, int K, float scale, const ocl::DeviceBuffer<float>& x,
                    const ocl::DeviceBuffer<float>& quat, const ocl::DeviceBuffer<float>& w, size_t n,
                    const ocl::DeviceBuffer<float>& v_means, const ocl::DeviceBuffer<float>& v_quats,
                    const ocl::DeviceBuffer<float>& v_scales, PoseGradBuffers& g) {
  if (A_.size() != static_cast<size_t>(K) * 12) throw std::logic_error("Pose::backward before forward with the same K");
  need(v_means.size(), n * 3, "Pose::backward: v_means");
  need(v_quats.size(), n * 4, "Pose::backward: v_quats");
  need(v_scales.size(), n * 3, "Pose::backward: v_scales");
  g.x.resize(ctx_, n * 3);
  g.q.resize(ctx_, n * 4);
  g.scales.resize(ctx_, n * 3);
  g.w.resize(ctx_, n * K);
  v_T_.resize(ctx_, n * 16);
  g.A.assign(static_cast<size_t>(K) * 12, 0.f);
  g.Q.assign(static_cast<size_t>(K) * 4, 0.f);
  if (n == 0) return;
  backward_.args(static_cast<cl_uint>(n), K, scale, A_.get(), Q_.get(), x.get(), quat.get(), w.get(), v_means.get(),
                 v_quats.get(), v_scales.get(), g.x.get(), g.q.get(), g.scales.get(), g.w.get(), v_T_.get());
  q.launch(backward_, cl::NDRange(ocl::round_up(n, kGroup)), cl::NDRange(kGroup));
  const size_t chunks = (n + kChunk - 1) / kChunk;
  partial_buf_.resize(ctx_, chunks * K * 16);
  joint_grads_.resize(ctx_, static_cast<size_t>(K) * 16);
  partials_.args(static_cast<cl_uint>(n), K, kChunk, w.get(), v_T_.get(), partial_buf_.get());
  q.launch(partials_, cl::NDRange(16, K, chunks), cl::NDRange(16, 1, 1));
  sum_.args(static_cast<cl_uint>(K * 16), static_cast<cl_uint>(chunks), partial_buf_.get(), joint_grads_.get());
  q.launch(sum_, cl::NDRange(ocl::round_up(K * 16, kGroup)), cl::NDRange(kGroup));
  const auto jg = joint_grads_.read(q);
  for (int k = 0; k < K; ++k) {
    for (int e = 0; e < 12; ++e) g.A[k * 12 + e] = jg[k * 16 + e];
    for (int e = 0; e < 4; ++e) g.Q[k * 4 + e] = jg[k * 16 + 12 + e];
  }
}

Heads::Heads(ocl::Context& ctx) : ctx_(ctx) {
  const auto prog = ctx.program("agent/heads.cl");
  sigmoid_ = ocl::Kernel(prog, "head_sigmoid");
  sigmoid_bwd_ = ocl::Kernel(prog, "head_sigmoid_backward");
  softmax_ = ocl::Kernel(prog, "head_softmax");
  softmax_bwd_ = ocl::Kernel(prog, "head_softmax_backward");
  geometry_ = ocl::Kernel(prog, "head_geometry");
  geometry_bwd_ = ocl::Kernel(prog, "head_geometry_backward");
  explicit_ = ocl::Kernel(prog, "head_explicit");
  explicit_bwd_ = ocl::Kernel(prog, "head_explicit_backward");
}

void Heads::explicit_gaussians(ocl::Queue& q, const ocl::DeviceBuffer<float>& s0, const ocl::DeviceBuffer<float>& ls,
                               const ocl::DeviceBuffer<float>& logit, size_t n, ocl::DeviceBuffer<float>& scales,
                               ocl::DeviceBuffer<float>& opacity) {
  need(s0.size(), n * 3, "Heads::explicit_gaussians: s0");
  need(ls.size(), n, "Heads::explicit_gaussians: log scales");
  need(logit.size(), n, "Heads::explicit_gaussians: opacity logits");
  scales.resize(ctx_, n * 3);
  opacity.resize(ctx_, n);
  explicit_.args(static_cast<cl_uint>(n), s0.get(), ls.get(), logit.get(), scales.get(), opacity.get());
  q.launch(explicit_, cl::NDRange(ocl::round_up(n, kGroup)), cl::NDRange(kGroup));
}

void Heads::explicit_gaussians_backward(ocl::Queue& q, const ocl::DeviceBuffer<float>& s0,
                                        const ocl::DeviceBuffer<float>& ls, const ocl::DeviceBuffer<float>& logit,
                                        size_t n, const ocl::DeviceBuffer<float>& v_s,
                                        const ocl::DeviceBuffer<float>& v_o, ocl::DeviceBuffer<float>& v_ls,
                                        ocl::DeviceBuffer<float>& v_logit) {
  need(s0.size(), n * 3, "Heads::explicit_gaussians_backward: s0");
  need(ls.size(), n, "Heads::explicit_gaussians_backward: log scales");
  need(logit.size(), n, "Heads::explicit_gaussians_backward: opacity logits");
  need(v_s.size(), n * 3, "Heads::explicit_gaussians_backward: v_s");
  need(v_o.size(), n, "Heads::explicit_gaussians_backward: v_o");
  v_ls.resize(ctx_, n);
  v_logit.resize(ctx_, n);
  explicit_bwd_.args(static_cast<cl_uint>(n), s0.get(), ls.get(), logit.get(), v_s.get(), v_o.get(), v_ls.get(),
                     v_logit.get());
  q.launch(explicit_bwd_, cl::NDRange(ocl::round_up(n, kGroup)), cl::NDRange(kGroup));
}

void Heads::geometry(ocl::Queue& q, const ocl::DeviceBuffer<float>& raw, const ocl::DeviceBuffer<float>& mu,
                     const ocl::DeviceBuffer<float>& q0, const ocl::DeviceBuffer<float>& s0, size_t n,
                     ocl::DeviceBuffer<float>& x, ocl::DeviceBuffer<float>& quats, ocl::DeviceBuffer<float>& scales) {
  const size_t n_pad = padded_count(n);
  need(raw.size(), n_pad * 10, "Heads::geometry: raw");
  need(mu.size(), n * 3, "Heads::geometry: mu");
  need(q0.size(), n * 4, "Heads::geometry: q0");
  need(s0.size(), n * 3, "Heads::geometry: s0");
  x.resize(ctx_, n * 3);
  quats.resize(ctx_, n * 4);
  scales.resize(ctx_, n * 3);
  geometry_.args(static_cast<cl_uint>(n), static_cast<cl_uint>(n_pad), raw.get(), mu.get(), q0.get(), s0.get(), x.get(),
                 quats.get(), scales.get());
  q.launch(geometry_, cl::NDRange(ocl::round_up(n, kGroup)), cl::NDRange(kGroup));
}

void Heads::geometry_backward(ocl::Queue& q, const ocl::DeviceBuffer<float>& raw, const ocl::DeviceBuffer<float>& s0,
                              size_t n, const ocl::DeviceBuffer<float>& v_x, const ocl::DeviceBuffer<float>& v_q,
                              const ocl::DeviceBuffer<float>& v_s, ocl::DeviceBuffer<float>& v_raw) {
  const size_t n_pad = padded_count(n);
  need(raw.size(), n_pad * 10, "Heads::geometry_backward: raw");
  need(v_x.size(), n * 3, "Heads::geometry_backward: v_x");
  need(v_q.size(), n * 4, "Heads::geometry_backward: v_q");
  need(v_s.size(), n * 3, "Heads::geometry_backward: v_s");
  v_raw.resize(ctx_, n_pad * 10);
  geometry_bwd_.args(static_cast<cl_uint>(n), static_cast<cl_uint>(n_pad), raw.get(), s0.get(), v_x.get(), v_q.get(),
                     v_s.get(), v_raw.get());
  q.launch(geometry_bwd_, cl::NDRange(ocl::round_up(n_pad, kGroup)), cl::NDRange(kGroup));
}

void Heads::sigmoid(ocl::Queue& q, const ocl::DeviceBuffer<float>& raw, size_t n, int F,
                    ocl::DeviceBuffer<float>& out) {
  const size_t n_pad = padded_count(n);
  need(raw.size(), n_pad * F, "Heads::sigmoid: raw");
  out.resize(ctx_, n * F);
  sigmoid_.args(static_cast<cl_uint>(n), static_cast<cl_uint>(n_pad), F, raw.get(), out.get());
  q.launch(sigmoid_, cl::NDRange(ocl::round_up(n, kGroup)), cl::NDRange(kGroup));
}

void Heads::sigmoid_backward(ocl::Queue& q, const ocl::DeviceBuffer<float>& raw, size_t n, int F,
                             const ocl::DeviceBuffer<float>& v_out, ocl::DeviceBuffer<float>& v_raw) {
  const size_t n_pad = padded_count(n);
  need(raw.size(), n_pad * F, "Heads::sigmoid_backward: raw");
  need(v_out.size(), n * F, "Heads::sigmoid_backward: v_out");
  v_raw.resize(ctx_, n_pad * F);
  sigmoid_bwd_.args(static_cast<cl_uint>(n), static_cast<cl_uint>(n_pad), F, raw.get(), v_out.get(), v_raw.get());
  q.launch(sigmoid_bwd_, cl::NDRange(ocl::round_up(n_pad, kGroup)), cl::NDRange(kGroup));
}

namespace {
void check_softmax(int K, float tau) {
  if (K < 1 || K > 64) throw std::invalid_argument(fmt::format("Heads::softmax: K = {}, expected 1..64", K));
  if (!(tau > 0)) throw std::invalid_argument(fmt::format("Heads::softmax: temperature {}, expected > 0", tau));
}
}  // namespace

void Heads::softmax(ocl::Queue& q, const ocl::DeviceBuffer<float>& raw, const ocl::DeviceBuffer<float>& prior, size_t n,
                    int K, float tau, ocl::DeviceBuffer<float>& out) {
  check_softmax(K, tau);
  const size_t n_pad = padded_count(n);
  need(raw.size(), n_pad * K, "Heads::softmax: raw");
  need(prior.size(), n * K, "Heads::softmax: prior");
  out.resize(ctx_, n * K);
  softmax_.args(static_cast<cl_uint>(n), static_cast<cl_uint>(n_pad), K, 1.f / tau, raw.get(), prior.get(), out.get());
  q.launch(softmax_, cl::NDRange(ocl::round_up(n, kGroup)), cl::NDRange(kGroup));
}

void Heads::softmax_backward(ocl::Queue& q, const ocl::DeviceBuffer<float>& raw, const ocl::DeviceBuffer<float>& prior,
                             size_t n, int K, float tau, const ocl::DeviceBuffer<float>& v_out,
                             ocl::DeviceBuffer<float>& v_raw) {
  check_softmax(K, tau);
  const size_t n_pad = padded_count(n);
  need(raw.size(), n_pad * K, "Heads::softmax_backward: raw");
  need(prior.size(), n * K, "Heads::softmax_backward: prior");
  need(v_out.size(), n * K, "Heads::softmax_backward: v_out");
  v_raw.resize(ctx_, n_pad * K);
  softmax_bwd_.args(static_cast<cl_uint>(n), static_cast<cl_uint>(n_pad), K, 1.f / tau, raw.get(), prior.get(),
                    v_out.get(), v_raw.get());
  q.launch(softmax_bwd_, cl::NDRange(ocl::round_up(n_pad, kGroup)), cl::NDRange(kGroup));
}

}  // namespace handsplat::ops
