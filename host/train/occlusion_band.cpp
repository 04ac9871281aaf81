// exposed_band and OcclusionBands (include/handsplat/train/occlusion_band.hpp).
#include "handsplat/train/occlusion_band.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "handsplat/models/pose_transforms.hpp"
#include "handsplat/train/depth_order.hpp"

namespace handsplat::train {

namespace {

void check(const OcclusionBandOptions& options) {
  if (options.band < 0 || !(options.tolerance >= 0) || !std::isfinite(options.tolerance))
    throw std::invalid_argument(
        fmt::format("occlusion band {} px and tolerance {} m, expected band >= 0 and a finite "
                    "tolerance >= 0",
                    options.band, options.tolerance));
}

}  // namespace

cv::Mat exposed_band(const cv::Mat& own_mask, const cv::Mat& others_mask, std::span<const float> own_depth,
                     std::span<const float> others_depth, const OcclusionBandOptions& options) {
  check(options);
  const auto ok = [&](const cv::Mat& m) {
    return m.type() == CV_8UC1 && m.size() == own_mask.size() && m.isContinuous();
  };
  const size_t P = own_mask.total();
  if (!ok(own_mask) || !ok(others_mask) || own_depth.size() != P || others_depth.size() != P)
    throw std::invalid_argument(fmt::format(
        "exposed_band: masks {}x{} and {}x{} (continuous CV_8UC1 expected), depths of {} and {} values for {} pixels",
        own_mask.cols, own_mask.rows, others_mask.cols, others_mask.rows, own_depth.size(), others_depth.size(), P));
  cv::Mat out = cv::Mat::zeros(own_mask.size(), CV_8UC1);
  if (options.band == 0 || P == 0) return out;
  cv::Mat near;
  const int k = 2 * options.band + 1;
  cv::dilate(own_mask, near, cv::Mat::ones(k, k, CV_8U), cv::Point(-1, -1), 1, cv::BORDER_CONSTANT, cv::Scalar(0));
  const auto* own = own_mask.ptr<uint8_t>();
  const auto* other = others_mask.ptr<uint8_t>();
  const auto* close = near.ptr<uint8_t>();
  auto* o = out.ptr<uint8_t>();
  for (size_t p = 0; p < P; ++p) {
    if (own[p] || !other[p] || !close[p]) continue;
    const float z = own_depth[p], z_other = others_depth[p];
    // Behind, or a surface of its own where the other agent's mesh has none: it may be hidden there.
    const bool may_be_hidden = std::isfinite(z) && (!std::isfinite(z_other) || z > z_other - options.tolerance);
    o[p] = may_be_hidden ? 0 : 1;
  }
  return out;
}

OcclusionBands::OcclusionBands(const io::Sequence& sequence, std::span<const AgentSpec> specs,
                               const OcclusionBandOptions& hands, const OcclusionBandOptions& object)
    : seq_(&sequence), hands_(hands), object_(object) {
  check(hands);
  check(object);
  for (const auto& s : specs) {
    if (!s.is_hand() && object.band > 0 && !(sequence.initial.object && sequence.initial.object->mesh.num_faces() > 0))
      throw std::invalid_argument(
          "single.occlusion_band_object: the object agent has no mesh in the initial estimate to judge its depth by");
    specs_.push_back(&s);
  }
  const size_t bytes = specs_.size() * sequence.frames.size() * sizeof(float) *
                       static_cast<size_t>(sequence.intrinsics.width) * sequence.intrinsics.height;
  if (bytes <= kMaxCachedBytes)
    for (const AgentSpec* s : specs_) {
      auto& per_frame = initial_depth_.emplace_back();
      for (int t = 0; t < sequence.num_frames(); ++t) per_frame.push_back(agent_depth(*s, s->initial.row(t)));
    }
}

void OcclusionBands::min_initial_depth(size_t agent_index, int t, std::vector<float>& depth) const {
  std::vector<float> drawn;
  if (agent_index >= initial_depth_.size())
    drawn = agent_depth(*specs_[agent_index], specs_[agent_index]->initial.row(t));
  const auto& d = drawn.empty() ? initial_depth_[agent_index].at(static_cast<size_t>(t)) : drawn;
  for (size_t p = 0; p < d.size(); ++p) depth[p] = std::min(depth[p], d[p]);
}

std::vector<float> OcclusionBands::agent_depth(const AgentSpec& spec, const double* row) const {
  const raster::Camera camera = seq_->intrinsics.camera();
  if (!spec.is_hand()) {
    if (!seq_->initial.object || seq_->initial.object->mesh.num_faces() == 0)  // no surface to be in front of
      return std::vector<float>(static_cast<size_t>(camera.width) * camera.height, INFINITY);
    const auto A = models::rigid_transform({row[0], row[1], row[2]}, {row[3], row[4], row[5]}, spec.object_scale);
    return posed_mesh_depth(camera, seq_->initial.object->mesh, A);
  }
  const auto p = models::HandParams::from_vector(Eigen::Map<const Eigen::Matrix<double, models::kNumParams, 1>>(row));
  return train::mesh_depth(camera, spec.hand->forward(p).vertices, spec.hand->data().faces);
}

cv::Mat OcclusionBands::exposed(int t, io::Agent agent, const double* own_row) const {
  const auto& frame = seq_->frames.at(static_cast<size_t>(t));
  const AgentSpec* own = nullptr;
  cv::Mat others = cv::Mat::zeros(frame.masks[static_cast<int>(agent)].size(), CV_8UC1);
  std::vector<float> others_depth(others.total(), INFINITY);
  for (size_t i = 0; i < specs_.size(); ++i) {
    const AgentSpec* s = specs_[i];
    if (s->which == agent) {
      own = s;
      continue;
    }
    others |= frame.masks[static_cast<int>(s->which)];
    min_initial_depth(i, t, others_depth);
  }
  if (!own) throw std::invalid_argument(fmt::format("OcclusionBands: no agent '{}'", io::agent_name(agent)));
  return exposed_band(frame.masks[static_cast<int>(agent)], others, agent_depth(*own, own_row), others_depth,
                      options_of(agent));
}

}  // namespace handsplat::train
