// One agent under training on one device context: its Triplane-Net (ops::Agent), its per-frame
// track (a hand's Φ θ β Γ, the object's Φ Γ), the chain from a frame's dL/dA_k back to that frame's
// parameters, the learnable tensors by name (for Adam and checkpoints), and the canonical Gaussians it
// exports. Partners: host/train/agent_model.cpp, host/train/single_stage.cpp, host/train/joint_stage.cpp.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "handsplat/io/sequence.hpp"
#include "handsplat/io/tensor_archive.hpp"
#include "handsplat/models/hand_model.hpp"
#include "handsplat/ops/agent/agent.hpp"
#include "handsplat/raster/gaussians.hpp"

namespace handsplat::train {

inline constexpr int kObjectParams = 6;  // [Φ(3), Γ(3)]

// Per-frame parameters [T, width] row-major: hands [Φ θ β Γ] (models::kNumParams, the order of
// HandParams::to_vector), the object [Φ Γ] (kObjectParams).
struct FrameTrack {
  int frames = 0;              // T
  int width = 0;               // parameters per frame
  std::vector<double> values;  // [T, width]

  double* row(int t) { return values.data() + static_cast<size_t>(t) * width; }
  const double* row(int t) const { return values.data() + static_cast<size_t>(t) * width; }
};

FrameTrack hand_track_values(const io::HandTrack& track);
FrameTrack object_track_values(const io::ObjectTrack& track);
// Back into the sequence structures (flat_hand_mean, mesh and scale are taken from `like`).
io::HandTrack to_hand_track(const FrameTrack& values, const io::HandTrack& like);
io::ObjectTrack to_object_track(const FrameTrack& values, const io::ObjectTrack& like);

// Everything needed to build an agent in any context (plain host data, shared read-only by the jobs).
struct AgentSpec {
  io::Agent which = io::Agent::kRight;
  const models::HandModel* hand = nullptr;  // null for the object
  double object_scale = 1.0;
  models::AgentInit init;
  ops::AgentConfig config;
  FrameTrack initial;
  std::vector<float> lbs_targets;  // hands: [n, 16] (ops::lbs_targets)

  bool is_hand() const { return hand != nullptr; }
  std::string name() const { return io::agent_name(which); }
};

// A learnable device tensor and its gradient of the last backward.
struct NamedTensor {
  std::string name;  // "means", "planes", "appearance.0.W", ...
  ocl::DeviceBuffer<float>* param;
  const ocl::DeviceBuffer<float>* grad;
  bool is_means = false;  // takes the centres' schedule instead of the network rate
  size_t row_width = 0;   // floats per Gaussian of a per-Gaussian tensor [n, w]; 0 = not per Gaussian
};

class AgentModel {
 public:
  AgentModel(ocl::Context& ctx, ocl::Queue& q, const AgentSpec& spec);

  const AgentSpec& spec() const { return *spec_; }
  bool is_hand() const { return spec_->is_hand(); }
  std::string name() const { return spec_->name(); }
  size_t size() const { return net.size(); }

  // A_k [K, 12] of frame t from the track; jac (hands) receives the Jacobians for frame_gradient.
  std::vector<double> transforms(int t, models::HandJacobians* jac = nullptr) const;
  // dL/d(row t of the track) from dL/dA_k of frame t's forward.
  std::vector<double> frame_gradient(int t, const std::vector<double>& v_transforms,
                                     const models::HandJacobians* jac) const;

  // Learnable tensors with the gradients of the last net.backward into grads.
  std::vector<NamedTensor> tensors();

  // Device tensors and track into / out of a checkpoint, names prefixed "<agent>/". An explicit
  // object's rows go with their count, and load() takes the archive's count (densification).
  void save(ocl::Queue& q, io::TensorArchive& archive) const;
  void load(ocl::Queue& q, const io::TensorArchive& archive);

  // The canonical Gaussians (identity pose: rest hand, object frame before its scale), colour RGB.
  raster::Gaussians canonical_gaussians(ocl::Queue& q);

  ops::Agent net;
  ops::AgentGrads grads;
  FrameTrack track;

 private:
  std::vector<std::pair<std::string, ocl::DeviceBuffer<float>*>> buffers();
  const AgentSpec* spec_;
};

}  // namespace handsplat::train
