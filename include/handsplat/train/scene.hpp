// Several agents rendered together: each is posed for the frame, their Gaussians are concatenated in
// agent order into one set and rasterized once, so occlusion between agents comes out of the shared
// depth order. Backward gives the combined gradients, which split_grads cuts back per agent.
// Partners: host/train/scene.cpp, host/train/joint_stage.cpp, host/train/outputs.cpp.
#pragma once

#include <array>
#include <vector>

#include "handsplat/ops/raster/rasterizer.hpp"
#include "handsplat/train/agent_model.hpp"

namespace handsplat::train {

class SceneRenderer {
 public:
  SceneRenderer(ocl::Context& ctx, const ops::RasterOptions& options);

  // Poses agents[i] for frame t (jacs, when given, receive each hand's Jacobians) and renders them from
  // camera over `background` (black by default) into frame.
  void forward(ocl::Queue& q, const std::vector<AgentModel*>& agents, int t, const raster::Camera& camera,
               ops::RasterFrame& frame, std::vector<models::HandJacobians>* jacs = nullptr,
               const std::array<float, 3>& background = {0.f, 0.f, 0.f});
  // forward() in two halves: pose and concatenate, then rasterize the combined set.
  void pose(ocl::Queue& q, const std::vector<AgentModel*>& agents, int t,
            std::vector<models::HandJacobians>* jacs = nullptr);
  void render(ocl::Queue& q, const raster::Camera& camera, ops::RasterFrame& frame,
              const std::array<float, 3>& background = {0.f, 0.f, 0.f});
  // Replaces the combined set by g (same agents and offsets as the last pose), e.g. a cached pose.
  void set_combined(ocl::Queue& q, const raster::Gaussians& g);
  // dL/d(combined Gaussians) from dL/dcolor (and dL/dα, when given) of the last forward, into grads().
  void backward(ocl::Queue& q, ops::RasterFrame& frame, const ocl::DeviceBuffer<float>& v_color,
                const ocl::DeviceBuffer<float>* v_alpha = nullptr);
  // Agent i's rows of grads() (means, quats, scales, opacities, colours).
  void split_grads(ocl::Queue& q, size_t i, ops::DeviceGaussianGrads& out) const;

  const ops::DeviceGaussians& combined() const { return combined_; }
  const ops::DeviceGaussianGrads& grads() const { return grads_; }
  // First Gaussian of agent i in the combined set; offsets().back() = total.
  const std::vector<size_t>& offsets() const { return offsets_; }
  ops::Rasterizer& rasterizer() { return raster_; }

 private:
  ocl::Context& ctx_;
  ops::Rasterizer raster_;
  std::vector<ops::DeviceGaussians> parts_;  // one per agent
  ops::DeviceGaussians combined_;            // the agents' Gaussians concatenated, [sum n_a, ...]
  ops::DeviceGaussianGrads grads_;           // dL/d(combined_), same shapes
  std::vector<size_t> offsets_;              // [agents + 1] first Gaussian of each agent in combined_, then the total
};

}  // namespace handsplat::train
