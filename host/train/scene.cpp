// SceneRenderer: concatenation by buffer copies (no host round trip), one rasterization, and the
// per-agent cut of the gradients. Partners: include/handsplat/train/scene.hpp.
#include "handsplat/train/scene.hpp"

#include <fmt/format.h>

namespace handsplat::train {

namespace {

// dst[dst_row ..) = src[src_row .. src_row + rows), rows of `width` floats.
void copy_rows(ocl::Queue& q, const ocl::DeviceBuffer<float>& src, size_t src_row, ocl::DeviceBuffer<float>& dst,
               size_t dst_row, size_t rows, size_t width) {
  if (rows == 0) return;
  const size_t b = sizeof(float) * width;
  ocl::guarded([&] { q.get().enqueueCopyBuffer(src.get(), dst.get(), src_row * b, dst_row * b, rows * b); });
}

}  // namespace

SceneRenderer::SceneRenderer(ocl::Context& ctx, const ops::RasterOptions& options) : ctx_(ctx), raster_(ctx, options) {}

void SceneRenderer::forward(ocl::Queue& q, const std::vector<AgentModel*>& agents, int t, const raster::Camera& camera,
                            ops::RasterFrame& frame, std::vector<models::HandJacobians>* jacs,
                            const std::array<float, 3>& background) {
  pose(q, agents, t, jacs);
  render(q, camera, frame, background);
}

void SceneRenderer::render(ocl::Queue& q, const raster::Camera& camera, ops::RasterFrame& frame,
                           const std::array<float, 3>& background) {
  raster_.forward(q, combined_, camera, background, frame);
}

void SceneRenderer::set_combined(ocl::Queue& q, const raster::Gaussians& g) {
  if (g.size() != offsets_.back())
    throw std::invalid_argument(
        fmt::format("SceneRenderer::set_combined: {} Gaussians, expected {}", g.size(), offsets_.back()));
  combined_.upload(ctx_, q, g);
}

void SceneRenderer::pose(ocl::Queue& q, const std::vector<AgentModel*>& agents, int t,
                         std::vector<models::HandJacobians>* jacs) {
  parts_.resize(agents.size());
  if (jacs) jacs->resize(agents.size());
  offsets_.assign(1, 0);
  for (size_t i = 0; i < agents.size(); ++i) {
    agents[i]->net.forward(q, agents[i]->transforms(t, jacs ? &(*jacs)[i] : nullptr), parts_[i]);
    offsets_.push_back(offsets_.back() + parts_[i].count);
  }
  const size_t n = offsets_.back();
  combined_.color_mode = raster::ColorMode::features(3);
  combined_.count = n;
  combined_.means.resize(ctx_, n * 3);
  combined_.quats.resize(ctx_, n * 4);
  combined_.scales.resize(ctx_, n * 3);
  combined_.opacities.resize(ctx_, n);
  combined_.colors.resize(ctx_, n * 3);
  for (size_t i = 0; i < parts_.size(); ++i) {
    const size_t o = offsets_[i], m = parts_[i].count;
    copy_rows(q, parts_[i].means, 0, combined_.means, o, m, 3);
    copy_rows(q, parts_[i].quats, 0, combined_.quats, o, m, 4);
    copy_rows(q, parts_[i].scales, 0, combined_.scales, o, m, 3);
    copy_rows(q, parts_[i].opacities, 0, combined_.opacities, o, m, 1);
    copy_rows(q, parts_[i].colors, 0, combined_.colors, o, m, 3);
  }
}

void SceneRenderer::backward(ocl::Queue& q, ops::RasterFrame& frame, const ocl::DeviceBuffer<float>& v_color,
                             const ocl::DeviceBuffer<float>* v_alpha) {
  raster_.backward(q, combined_, frame, v_color, v_alpha, nullptr, grads_);
}

void SceneRenderer::split_grads(ocl::Queue& q, size_t i, ops::DeviceGaussianGrads& out) const {
  const size_t o = offsets_.at(i), m = offsets_.at(i + 1) - o;
  out.means.resize(ctx_, m * 3);
  out.quats.resize(ctx_, m * 4);
  out.scales.resize(ctx_, m * 3);
  out.opacities.resize(ctx_, m);
  out.colors.resize(ctx_, m * 3);
  copy_rows(q, grads_.means, o, out.means, 0, m, 3);
  copy_rows(q, grads_.quats, o, out.quats, 0, m, 4);
  copy_rows(q, grads_.scales, o, out.scales, 0, m, 3);
  copy_rows(q, grads_.opacities, o, out.opacities, 0, m, 1);
  copy_rows(q, grads_.colors, o, out.colors, 0, m, 3);
}

}  // namespace handsplat::train
