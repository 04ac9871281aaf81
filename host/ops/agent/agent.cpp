// The device agent (include/handsplat/ops/agent/agent.hpp): sequences triplane sampling, the decoders,
// the heads and posing forward, and their vjps backward, summing the two paths into μ (triplane position
// and posing) and into the features (appearance and deformation) with kernels/util/axpy.cl.
#include "handsplat/ops/agent/agent.hpp"

#include <fmt/format.h>

#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>

#include "handsplat/models/pose_transforms.hpp"

namespace handsplat::ops {
namespace {

std::array<float, 3> grow(const std::array<float, 3>& lo, const std::array<float, 3>& hi, float m, bool upper) {
  std::array<float, 3> r{};
  for (int a = 0; a < 3; ++a) {
    const float ext = std::max(hi[a] - lo[a], 1e-3f);
    r[a] = upper ? hi[a] + m * ext : lo[a] - m * ext;
  }
  return r;
}

// Hidden layers: Kaiming-uniform; the last layer zero, so the initial colour is sigmoid(0) = 0.5 (grey)
// and the initial LBS weights equal the prior.
std::vector<AgentLayer> init_layers(ocl::Context& ctx, ocl::Queue& q, const std::vector<int>& dims, std::mt19937& rng) {
  std::vector<AgentLayer> out;
  for (size_t l = 0; l + 1 < dims.size(); ++l) {
    const bool last = l + 2 == dims.size();
    const float bound = last ? 0.f : std::sqrt(6.f / static_cast<float>(dims[l]));
    std::uniform_real_distribution<float> u(-bound, bound);
    std::vector<float> W(static_cast<size_t>(dims[l]) * dims[l + 1]), b(dims[l + 1], 0.f);
    for (auto& w : W) w = last ? 0.f : u(rng);
    out.push_back({ocl::DeviceBuffer<float>(ctx, q, std::span<const float>(W)),
                   ocl::DeviceBuffer<float>(ctx, q, std::span<const float>(b))});
  }
  return out;
}

std::vector<int> dims_of(int in, const std::vector<int>& hidden, int out) {
  std::vector<int> d{in};
  d.insert(d.end(), hidden.begin(), hidden.end());
  d.push_back(out);
  return d;
}

}  // namespace

Agent::Agent(ocl::Context& ctx, ocl::Queue& q, const models::AgentInit& init, const AgentConfig& config)
    : ctx_(ctx),
      config_(config),
      n_(static_cast<size_t>(init.count)),
      K_(init.joints > 0 ? init.joints : 1),
      triplane_(ctx, config.resolution, config.channels, grow(init.lo, init.hi, config.box_margin, false),
                grow(init.lo, init.hi, config.box_margin, true)),
      pose_(ctx),
      heads_(ctx),
      axpy_(ctx.program("util/axpy.cl"), "axpy") {
  if (init.means.size() != n_ * 3 || init.quats.size() != n_ * 4 || init.scales.size() != n_ * 3 ||
      init.weights.size() != n_ * static_cast<size_t>(init.joints))
    throw std::invalid_argument(
        fmt::format("Agent: the initialisation of {} Gaussians has inconsistent array sizes", n_));
  if (!(config.lbs_temperature > 0)) throw std::invalid_argument("AgentConfig.lbs_temperature must be > 0");
  std::mt19937 rng(config.seed);
  means = ocl::DeviceBuffer<float>(ctx, q, std::span<const float>(init.means));
  quats0_ = ocl::DeviceBuffer<float>(ctx, q, std::span<const float>(init.quats));
  scales0_ = ocl::DeviceBuffer<float>(ctx, q, std::span<const float>(init.scales));
  // Small random planes: zero planes would zero every hidden activation's gradient path.
  std::normal_distribution<float> nd(0.f, 0.1f);
  std::vector<float> p(triplane_.plane_floats());
  for (auto& v : p) v = nd(rng);
  planes = ocl::DeviceBuffer<float>(ctx, q, std::span<const float>(p));
  const int F = 3 * config.channels;
  appearance = init_layers(ctx, q, dims_of(F, config.appearance, 3), rng);
  auto d = dims_of(F, config.appearance, 3);
  for (size_t l = 0; l + 1 < d.size(); ++l) app_layers_.emplace_back(ctx, d[l], d[l + 1], l + 2 < d.size());
  app_z_.resize(app_layers_.size());
  app_y_.resize(app_layers_.size());
  if (init.joints > 0) {
    std::vector<float> prior(n_ * K_);
    for (size_t i = 0; i < prior.size(); ++i)
      prior[i] = config.lbs_temperature * std::log(std::max(init.weights[i], 0.f) + 1e-6f);
    prior_ = ocl::DeviceBuffer<float>(ctx, q, std::span<const float>(prior));
    weights0_ = ocl::DeviceBuffer<float>(ctx, q, std::span<const float>(init.weights));
    if (config.learn_lbs) {
      deformation = init_layers(ctx, q, dims_of(F, config.deformation, K_), rng);
      d = dims_of(F, config.deformation, K_);
      for (size_t l = 0; l + 1 < d.size(); ++l) def_layers_.emplace_back(ctx, d[l], d[l + 1], l + 2 < d.size());
      def_z_.resize(def_layers_.size());
      def_y_.resize(def_layers_.size());
    }
  } else {
    weights0_ = ocl::DeviceBuffer<float>(ctx, q, std::span<const float>(std::vector<float>(n_, 1.f)));
  }
  if (config.learn_geometry) {
    geometry = init_layers(ctx, q, dims_of(F, config.geometry, 10), rng);
    d = dims_of(F, config.geometry, 10);
    for (size_t l = 0; l + 1 < d.size(); ++l) geo_layers_.emplace_back(ctx, d[l], d[l + 1], l + 2 < d.size());
    geo_z_.resize(geo_layers_.size());
    geo_y_.resize(geo_layers_.size());
  }
  ones_ = ocl::DeviceBuffer<float>(ctx, q, std::span<const float>(std::vector<float>(n_, config.opacity)));
  if (config.explicit_gaussians) {
    if (init.joints > 0 || config.learn_geometry)
      throw std::invalid_argument("AgentConfig.explicit_gaussians: objects only (joints = 0), without learn_geometry");
    const float o = std::clamp(config.opacity, 0.01f, 0.99f);
    log_scales = ocl::DeviceBuffer<float>(ctx, q, std::span<const float>(std::vector<float>(n_, 0.f)));
    opacity_logits =
        ocl::DeviceBuffer<float>(ctx, q, std::span<const float>(std::vector<float>(n_, std::log(o / (1.f - o)))));
  }
}

GaussianRows Agent::gaussian_rows(ocl::Queue& q) const {
  if (!config_.explicit_gaussians) throw std::logic_error("Agent::gaussian_rows: the agent is not explicit");
  return {n_, means.read(q), quats0_.read(q), scales0_.read(q), log_scales.read(q), opacity_logits.read(q)};
}

void Agent::set_gaussians(ocl::Queue& q, const GaussianRows& r) {
  if (!config_.explicit_gaussians) throw std::logic_error("Agent::set_gaussians: the agent is not explicit");
  const size_t n = r.count;
  if (n < 1 || r.means.size() != n * 3 || r.quats.size() != n * 4 || r.scales.size() != n * 3 ||
      r.log_scales.size() != n || r.opacity_logits.size() != n)
    throw std::invalid_argument(fmt::format(
        "Agent::set_gaussians: {} Gaussians with {} mean, {} quat, {} scale, {} log-scale and {} opacity floats", n,
        r.means.size(), r.quats.size(), r.scales.size(), r.log_scales.size(), r.opacity_logits.size()));
  for (const auto* v : {&r.means, &r.quats, &r.scales, &r.log_scales, &r.opacity_logits})
    for (float x : *v)
      if (!std::isfinite(x)) throw std::invalid_argument("Agent::set_gaussians: a value is not finite");
  n_ = n;
  means = ocl::DeviceBuffer<float>(ctx_, q, std::span<const float>(r.means));
  quats0_ = ocl::DeviceBuffer<float>(ctx_, q, std::span<const float>(r.quats));
  scales0_ = ocl::DeviceBuffer<float>(ctx_, q, std::span<const float>(r.scales));
  log_scales = ocl::DeviceBuffer<float>(ctx_, q, std::span<const float>(r.log_scales));
  opacity_logits = ocl::DeviceBuffer<float>(ctx_, q, std::span<const float>(r.opacity_logits));
  weights0_ = ocl::DeviceBuffer<float>(ctx_, q, std::span<const float>(std::vector<float>(n_, 1.f)));
  ones_ = ocl::DeviceBuffer<float>(ctx_, q, std::span<const float>(std::vector<float>(n_, config_.opacity)));
  Ad_.clear();  // the next backward needs a forward at the new count
}

void Agent::run_mlp(ocl::Queue& q, std::vector<Dense>& layers, std::vector<AgentLayer>& params,
                    std::vector<ocl::DeviceBuffer<float>>& z, std::vector<ocl::DeviceBuffer<float>>& y) {
  const size_t n_pad = padded_count(n_);
  for (size_t l = 0; l < layers.size(); ++l)
    layers[l].forward(q, l ? y[l - 1] : feats_, params[l].W, params[l].b, n_pad, z[l], y[l]);
}

void Agent::forward(ocl::Queue& q, const std::vector<double>& transforms, DeviceGaussians& out) {
  if (transforms.size() != static_cast<size_t>(K_) * 12)
    throw std::invalid_argument(
        fmt::format("Agent::forward: {} transform floats, expected K*12 = {}", transforms.size(), K_ * 12));
  Ad_ = transforms;
  Qd_ = models::joint_quats(K_, Ad_);
  A_.assign(Ad_.begin(), Ad_.end());
  // An object's block is s R: its Gaussians grow by s too (s = cbrt det; hands' blocks are rotations).
  scale_ = 1.f;
  if (K_ == 1) {
    Eigen::Matrix3d M;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) M(r, c) = Ad_[4 * r + c];
    scale_ = static_cast<float>(std::cbrt(M.determinant()));
  }
  Q_.assign(Qd_.begin(), Qd_.end());
  triplane_.forward(q, planes, means, n_, feats_);
  run_mlp(q, app_layers_, appearance, app_z_, app_y_);
  out.color_mode = raster::ColorMode::features(3);
  out.count = n_;
  heads_.sigmoid(q, app_y_.back(), n_, 3, out.colors);
  const ocl::DeviceBuffer<float>* w = &weights0_;
  if (!def_layers_.empty()) {
    run_mlp(q, def_layers_, deformation, def_z_, def_y_);
    heads_.softmax(q, def_y_.back(), prior_, n_, K_, config_.lbs_temperature, lbs_);
    w = &lbs_;
  }
  const ocl::DeviceBuffer<float>*x = &means, *qq = &quats0_, *ss = &scales0_;
  if (config_.explicit_gaussians) {
    out.opacities.resize(ctx_, n_);
    heads_.explicit_gaussians(q, scales0_, log_scales, opacity_logits, n_, sx_, out.opacities);
    ss = &sx_;
  }
  if (!geo_layers_.empty()) {
    run_mlp(q, geo_layers_, geometry, geo_z_, geo_y_);
    heads_.geometry(q, geo_y_.back(), means, quats0_, scales0_, n_, xc_, qc_, sc_);
    x = &xc_;
    qq = &qc_;
    ss = &sc_;
  }
  pose_.forward(q, K_, A_, Q_, scale_, *x, *qq, *ss, *w, n_, out.means, out.quats, out.scales);
  if (config_.explicit_gaussians) return;
  out.opacities.resize(ctx_, n_);
  ocl::guarded([&] { q.get().enqueueCopyBuffer(ones_.get(), out.opacities.get(), 0, 0, n_ * sizeof(float)); });
}

void Agent::axpy(ocl::Queue& q, size_t count, const ocl::DeviceBuffer<float>& x, ocl::DeviceBuffer<float>& y) {
  axpy_.args(static_cast<cl_uint>(count), 1.f, x.get(), y.get());
  q.launch(axpy_, cl::NDRange(ocl::round_up((count + 15) / 16, 64)), cl::NDRange(64));
}

void Agent::back_mlp(ocl::Queue& q, std::vector<Dense>& layers, std::vector<AgentLayer>& params,
                     std::vector<ocl::DeviceBuffer<float>>& z, std::vector<ocl::DeviceBuffer<float>>& y,
                     const ocl::DeviceBuffer<float>& v_out, std::vector<AgentLayer>& grads,
                     ocl::DeviceBuffer<float>& v_feats) {
  const size_t n_pad = padded_count(n_);
  grads.resize(layers.size());
  const ocl::DeviceBuffer<float>* v = &v_out;
  ocl::DeviceBuffer<float>* bufs[2] = {&v_mlp_a_, &v_mlp_b_};
  for (size_t l = layers.size(); l-- > 0;) {
    ocl::DeviceBuffer<float>* vx = l == 0 ? &v_feats : bufs[l % 2];
    layers[l].backward(q, l ? y[l - 1] : feats_, params[l].W, z[l], *v, n_pad, vx, grads[l].W, grads[l].b);
    v = vx;
  }
}

void Agent::backward(ocl::Queue& q, const DeviceGaussianGrads& v, AgentGrads& g,
                     const ocl::DeviceBuffer<float>* v_lbs) {
  if (Ad_.empty()) throw std::logic_error("Agent::backward before forward");
  const ocl::DeviceBuffer<float>& w = def_layers_.empty() ? weights0_ : lbs_;
  PoseGradBuffers pg;
  const bool geo = !geo_layers_.empty();
  pose_.backward(q, K_, scale_, geo ? xc_ : means, geo ? qc_ : quats0_, w, n_, v.means, v.quats, v.scales, pg);
  if (config_.explicit_gaussians) {
    // pg.scales and pg.q are dL/d(the pose's inputs): s0 exp(ℓ) and the learned rotations themselves.
    heads_.explicit_gaussians_backward(q, scales0_, log_scales, opacity_logits, n_, pg.scales, v.opacities,
                                       g.log_scales, g.opacity_logits);
    g.quats.resize(ctx_, n_ * 4);
    ocl::guarded([&] { q.get().enqueueCopyBuffer(pg.q.get(), g.quats.get(), 0, 0, n_ * 4 * sizeof(float)); });
  }
  // Appearance path.
  heads_.sigmoid_backward(q, app_y_.back(), n_, 3, v.colors, v_raw_);
  back_mlp(q, app_layers_, appearance, app_z_, app_y_, v_raw_, g.appearance, v_feats_);
  if (!def_layers_.empty()) {
    if (v_lbs) {
      if (v_lbs->size() != n_ * K_)
        throw std::invalid_argument(
            fmt::format("Agent::backward: v_lbs has {} floats, expected n*K = {}", v_lbs->size(), n_ * K_));
      axpy(q, n_ * K_, *v_lbs, pg.w);
    }
    heads_.softmax_backward(q, def_y_.back(), prior_, n_, K_, config_.lbs_temperature, pg.w, v_raw_);
    back_mlp(q, def_layers_, deformation, def_z_, def_y_, v_raw_, g.deformation, v_feats2_);
    axpy(q, padded_count(n_) * 3 * config_.channels, v_feats2_, v_feats_);
  }
  if (geo) {
    heads_.geometry_backward(q, geo_y_.back(), scales0_, n_, pg.x, pg.q, pg.scales, v_raw_geo_);
    back_mlp(q, geo_layers_, geometry, geo_z_, geo_y_, v_raw_geo_, g.geometry, v_feats3_);
    axpy(q, padded_count(n_) * 3 * config_.channels, v_feats3_, v_feats_);
  }
  triplane_.backward(q, planes, means, n_, v_feats_, g.planes, v_means_tri_);
  g.means.resize(ctx_, n_ * 3);
  ocl::guarded([&] { q.get().enqueueCopyBuffer(pg.x.get(), g.means.get(), 0, 0, n_ * 3 * sizeof(float)); });
  axpy(q, n_ * 3, v_means_tri_, g.means);
  g.transforms.assign(pg.A.begin(), pg.A.end());
  models::fold_quat_grads(K_, Ad_, Qd_, std::vector<double>(pg.Q.begin(), pg.Q.end()), g.transforms);
}

}  // namespace handsplat::ops
