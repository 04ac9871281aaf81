// One Gaussian agent on the device: triplane features at the canonical centres μ, an appearance decoder
// (colour, sigmoid) and for hands a deformation decoder (LBS weights, softmax over 16 joints), posed by
// the frame's transforms into ops::DeviceGaussians for the rasterizer; backward from the rasterizer's
// DeviceGaussianGrads to μ, the planes, every weight and bias, and dL/dA_k of the frame's transforms.
// This is the released-code configuration (hand rotation, scale and offset fixed at their initial
// values, opacity constant) by default; AgentConfig::learn_geometry adds the paper's geometry head.
// Partners: host/ops/agent/agent.cpp, include/handsplat/ops/agent/agent_ops.hpp, tests/ops/test_agent_model.cpp.
#pragma once

#include <memory>

#include "handsplat/models/agent_init.hpp"
#include "handsplat/ops/agent/agent_ops.hpp"
#include "handsplat/ops/raster/rasterizer.hpp"

namespace handsplat::ops {

struct AgentConfig {
  int resolution = 256;                       // R
  int channels = 32;                          // C (decoder input 3C)
  std::vector<int> appearance = {64, 64};     // hidden widths (HUGS), then a 3-wide colour head
  std::vector<int> deformation = {128, 128};  // hidden widths, then a K-wide LBS head (hands only)
  float lbs_temperature = 1.f;                // τ of the LBS softmax
  bool learn_lbs = true;                      // hands: decode LBS weights (else the initial ones)
  bool learn_geometry = false;  // paper mode: decode (δq, δs, δx); false = the released code's fixed geometry
  std::vector<int> geometry = {128, 128};  // hidden widths, then the 10-wide geometry head
  float opacity = 1.f;                     // constant opacity (released code: 1 for hands)
  // Objects only (K = 1), not with learn_geometry: each Gaussian's rotation, one log scale ℓ (all three
  // axes, s = s0 exp(ℓ)) and opacity logit are learned tensors (3DGS's parameters; the triplane still
  // decodes colour), and set_gaussians() may change the count (densification, train/densify.hpp).
  // The opacities start at min(opacity, 0.99).
  bool explicit_gaussians = false;
  unsigned seed = 1;        // weight initialisation
  float box_margin = 0.1f;  // triplane box = init bounding box grown by this fraction
};

struct AgentLayer {
  ocl::DeviceBuffer<float> W, b;  // [out, in], [out]
};

struct AgentGrads {
  ocl::DeviceBuffer<float> means;   // dL/dμ [n, 3]
  ocl::DeviceBuffer<float> planes;  // [3, R, R, C]
  std::vector<AgentLayer> appearance, deformation, geometry;
  std::vector<double> transforms;  // dL/dA_k [K, 12] with the rotation path folded in (models::fold_quat_grads)
  // AgentConfig::explicit_gaussians: dL/d(rotations [n, 4], log_scales [n], opacity_logits [n]).
  ocl::DeviceBuffer<float> quats, log_scales, opacity_logits;
};

// Every per-Gaussian row of an explicit agent, as set_gaussians takes them (host copies).
struct GaussianRows {
  size_t count = 0;
  std::vector<float> means;           // [n, 3] canonical centres
  std::vector<float> quats;           // [n, 4] (w, x, y, z), learned rotations
  std::vector<float> scales;          // [n, 3] base scales s0 (the initial disc; split children's own)
  std::vector<float> log_scales;      // [n] ℓ
  std::vector<float> opacity_logits;  // [n]
};

class Agent {
 public:
  // K = init.joints (16: hand, LBS) or 1 for an object (init.joints = 0).
  Agent(ocl::Context& ctx, ocl::Queue& q, const models::AgentInit& init, const AgentConfig& config = {});

  size_t size() const { return n_; }
  int joints() const { return K_; }
  const AgentConfig& config() const { return config_; }

  // Learnable state (device), in the layouts of the kernels.
  ocl::DeviceBuffer<float> means;   // μ [n, 3] canonical
  ocl::DeviceBuffer<float> planes;  // [3, R, R, C]
  std::vector<AgentLayer> appearance, deformation, geometry;
  // AgentConfig::explicit_gaussians (else empty): ℓ [n] and opacity logits [n]; the rotations are rotations().
  ocl::DeviceBuffer<float> log_scales, opacity_logits;
  ocl::DeviceBuffer<float>& rotations() { return quats0_; }  // [n, 4]: learned when explicit, else fixed
  bool explicit_gaussians() const { return config_.explicit_gaussians; }

  // Explicit agents: the per-Gaussian rows, and a new set of them (any count >= 1; the triplane,
  // decoders and their boxes stay). Throws std::logic_error on an agent that is not explicit and
  // std::invalid_argument on inconsistent sizes or a non-finite value.
  GaussianRows gaussian_rows(ocl::Queue& q) const;
  void set_gaussians(ocl::Queue& q, const GaussianRows& rows);

  // Poses with transforms [K, 12] (hands: HandOutput::transforms; objects: models::rigid_transform(Φ, Γ, s)).
  void forward(ocl::Queue& q, const std::vector<double>& transforms, DeviceGaussians& out);
  // Needs the last forward. Blocks (reads the joint gradients). v_lbs, when given, is dL/d(the LBS
  // weights of the last forward) [n, K] (e.g. from ops::LbsLoss), added to the rasterizer's path.
  void backward(ocl::Queue& q, const DeviceGaussianGrads& v, AgentGrads& grads,
                const ocl::DeviceBuffer<float>* v_lbs = nullptr);

  // The skinning weights of the last forward [n, K]: decoded when learn_lbs, else the initial ones.
  const ocl::DeviceBuffer<float>& lbs_weights() const { return def_layers_.empty() ? weights0_ : lbs_; }
  bool decodes_lbs() const { return !def_layers_.empty(); }

 private:
  void run_mlp(ocl::Queue& q, std::vector<Dense>& layers, std::vector<AgentLayer>& params,
               std::vector<ocl::DeviceBuffer<float>>& z, std::vector<ocl::DeviceBuffer<float>>& y);
  void back_mlp(ocl::Queue& q, std::vector<Dense>& layers, std::vector<AgentLayer>& params,
                std::vector<ocl::DeviceBuffer<float>>& z, std::vector<ocl::DeviceBuffer<float>>& y,
                const ocl::DeviceBuffer<float>& v_out, std::vector<AgentLayer>& grads,
                ocl::DeviceBuffer<float>& v_feats);
  void axpy(ocl::Queue& q, size_t count, const ocl::DeviceBuffer<float>& x, ocl::DeviceBuffer<float>& y);

  ocl::Context& ctx_;
  AgentConfig config_;
  size_t n_;
  int K_;
  TriplaneSampler triplane_;
  Pose pose_;
  Heads heads_;
  ocl::Kernel axpy_;
  std::vector<Dense> app_layers_, def_layers_, geo_layers_;
  // Canonical Gaussians: quats0_ [n, 4], scales0_ [n, 3], weights0_ [n, K] the initial skinning weights,
  // prior_ [n, K] τ log of them (the softmax head's offset), ones_ [n] the constant opacity.
  ocl::DeviceBuffer<float> quats0_, scales0_, weights0_, prior_, ones_;
  // feats_ [3C, n_pad] the triplane samples (feature-major), lbs_ [n, K] the decoded skinning weights,
  // v_raw_ [F, n_pad] dL/d(a head's raw output), v_feats_ / v_feats2_ / v_feats3_ [3C, n_pad] dL/dfeats of
  // the appearance, deformation and geometry paths, v_mlp_a_ / v_mlp_b_ [width, n_pad] the hidden layers'
  // gradients in turn, v_means_tri_ [n, 3] dL/dμ through the triplane sampling.
  ocl::DeviceBuffer<float> feats_, lbs_, v_raw_, v_feats_, v_feats2_, v_mlp_a_, v_mlp_b_, v_means_tri_;
  // Geometry head: xc_ [n, 3], qc_ [n, 4], sc_ [n, 3] the corrected canonical Gaussians, v_raw_geo_ [10, n_pad].
  ocl::DeviceBuffer<float> xc_, qc_, sc_, v_raw_geo_, v_feats3_;
  ocl::DeviceBuffer<float> sx_;  // explicit: s0 exp(ℓ) [n, 3] of the last forward
  // Per layer: z [out, n_pad] the pre-activation, y [out, n_pad] the output.
  std::vector<ocl::DeviceBuffer<float>> app_z_, app_y_, def_z_, def_y_, geo_z_, geo_y_;
  std::vector<float> A_, Q_;     // [K, 12], [K, 4] of the last forward, as the pose kernel takes them
  std::vector<double> Ad_, Qd_;  // the same in double, for the fold of dL/dQ into dL/dA
  float scale_ = 1.f;            // an object's uniform scale (cbrt det of its block); 1 for hands
};

}  // namespace handsplat::ops
