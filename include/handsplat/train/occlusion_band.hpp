// Stage 1 renders each agent alone, so another agent's pixels are neither target nor background for
// it, and nothing stops a finger's splats from spreading over the object it lies on: the composite then
// shows a fringe of skin around every finger (box seed 5, flat, exact parameters: the object's first
// ring of pixels around the hands was 76-79 % of the way to the hand's colour and held 40-86 % of the
// object's error). An agent can be under another agent's pixel only where it is behind that agent,
// and the posed meshes say where that can be: within `band` pixels of the agent's own mask, another
// agent's pixel becomes background for it unless the agent's mesh covers that pixel behind the mesh of
// the agent seen there. Partners: host/train/occlusion_band.cpp, host/train/single_stage.cpp,
// tests/train/test_occlusion_band.cpp.
#pragma once

#include <opencv2/core.hpp>
#include <span>
#include <vector>

#include "handsplat/io/sequence.hpp"
#include "handsplat/train/agent_model.hpp"

namespace handsplat::train {

struct OcclusionBandOptions {
  int band = 0;            // pixels (Chebyshev distance from the agent's mask); 0 = off
  double tolerance = 0.0;  // metres: the agent's mesh counts as behind where it is deeper than the other's minus this
};

// [H, W] CV_8UC1, 1 where a pixel lies in `others_mask` but not in `own_mask`, within options.band
// pixels of own_mask, and own_depth there is not behind others_depth (+inf: no surface; a pixel where
// only the own mesh has a surface counts as possibly hidden). Masks: CV_8UC1 0/non-zero of one size;
// depths [H, W] camera-space z. Throws std::invalid_argument on other shapes or a negative band.
cv::Mat exposed_band(const cv::Mat& own_mask, const cv::Mat& others_mask, std::span<const float> own_depth,
                     std::span<const float> others_depth, const OcclusionBandOptions& options);

// The band for every agent of a sequence in stage 1: the other agents' meshes are posed by the
// initial estimate (the jobs run in parallel and do not see each other's parameters), the agent's own
// by the parameters it is trained with now. The initial meshes' depth maps are drawn once, up to
// kMaxCachedBytes (beyond that, per call); const and thread-safe after construction.
class OcclusionBands {
 public:
  // specs: the agents of `sequence` (the object's mesh is the sequence's initial object mesh); the
  // hands' band and the object's.
  OcclusionBands(const io::Sequence& sequence, std::span<const AgentSpec> specs, const OcclusionBandOptions& hands,
                 const OcclusionBandOptions& object);

  bool enabled(io::Agent agent) const { return options_of(agent).band > 0; }
  // [H, W] depth of `spec`'s mesh posed by one row of its track (hands [Φ θ β Γ], the object [Φ Γ]).
  std::vector<float> agent_depth(const AgentSpec& spec, const double* row) const;
  // exposed_band of `agent` in frame t, its own mesh posed by `own_row`.
  cv::Mat exposed(int t, io::Agent agent, const double* own_row) const;

 private:
  const OcclusionBandOptions& options_of(io::Agent agent) const {
    return agent == io::Agent::kObject ? object_ : hands_;
  }
  // depth = min(depth, the depth map of agent agent_index's initial mesh in frame t).
  void min_initial_depth(size_t agent_index, int t, std::vector<float>& depth) const;

  static constexpr size_t kMaxCachedBytes = size_t{256} << 20;
  const io::Sequence* seq_;
  std::vector<const AgentSpec*> specs_;
  OcclusionBandOptions hands_, object_;
  std::vector<std::vector<std::vector<float>>> initial_depth_;  // [agent][frame] -> [H, W], when cached
};

}  // namespace handsplat::train
