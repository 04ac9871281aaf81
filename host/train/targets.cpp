// TargetImages: 8-bit frames and masks to planar float targets. Partners: include/handsplat/train/targets.hpp.
#include "handsplat/train/targets.hpp"

#include <fmt/format.h>

#include <cmath>
#include <limits>
#include <stdexcept>

namespace handsplat::train {

TargetImages::TargetImages(const io::Sequence& sequence)
    : frames_(&sequence.frames),
      agents_(sequence.agents),
      width_(sequence.intrinsics.width),
      height_(sequence.intrinsics.height) {
  for (size_t t = 0; t < sequence.frames.size(); ++t) {
    const auto& f = sequence.frames[t];
    if (f.image.empty() || f.image.cols != width_ || f.image.rows != height_ || f.image.type() != CV_8UC3)
      throw std::invalid_argument(
          fmt::format("frame {} ({}): image not loaded as {}x{} RGB", t, f.image_file.string(), width_, height_));
    for (io::Agent a : agents_) {
      const cv::Mat& m = f.masks[static_cast<int>(a)];
      if (m.empty() || m.cols != width_ || m.rows != height_ || m.type() != CV_8UC1)
        throw std::invalid_argument(
            fmt::format("frame {}: the {} mask is not loaded as {}x{}", t, io::agent_name(a), width_, height_));
    }
  }
}

void TargetImages::host_planes(int t, std::optional<io::Agent> agent, std::vector<float>& gt, std::vector<float>& mask,
                               std::vector<float>& union_mask, const cv::Mat* exposed) const {
  const auto& f = (*frames_).at(static_cast<size_t>(t));
  const size_t P = static_cast<size_t>(width_) * height_;
  gt.assign(3 * P, 0.f);
  mask.assign(P, 0.f);
  union_mask.assign(P, 0.f);
  const cv::Mat* own = agent ? &f.masks[static_cast<int>(*agent)] : nullptr;
  if (own && own->empty()) throw std::invalid_argument(fmt::format("frame {}: no {} mask", t, io::agent_name(*agent)));
  if (exposed && (exposed->type() != CV_8UC1 || exposed->cols != width_ || exposed->rows != height_))
    throw std::invalid_argument(fmt::format("frame {}: exposed-band map is {}x{} of type {}, expected {}x{} CV_8UC1", t,
                                            exposed->cols, exposed->rows, exposed->type(), width_, height_));
  for (int y = 0; y < height_; ++y) {
    const auto* rgb = f.image.ptr<uint8_t>(y);
    for (int x = 0; x < width_; ++x) {
      const size_t p = static_cast<size_t>(y) * width_ + x;
      float u = 0.f;
      for (io::Agent a : agents_) u = std::max(u, f.masks[static_cast<int>(a)].at<uint8_t>(y, x) ? 1.f : 0.f);
      if (exposed && exposed->at<uint8_t>(y, x)) u = 0.f;
      union_mask[p] = u;
      const float m = own ? (own->at<uint8_t>(y, x) ? 1.f : 0.f) : u;
      mask[p] = m;
      for (int c = 0; c < 3; ++c) gt[c * P + p] = m * static_cast<float>(rgb[3 * x + c]) / 255.f;
    }
  }
}

void TargetImages::upload(const ocl::Context& ctx, ocl::Queue& q, int t, std::optional<io::Agent> agent,
                          DeviceTargets& out, const float* background, const cv::Mat* exposed) const {
  std::vector<float> gt, mask, u;
  host_planes(t, agent, gt, mask, u, exposed);
  out.mask_area = 0.0;
  out.background_area = 0.0;
  for (size_t p = 0; p < mask.size(); ++p) {
    out.mask_area += mask[p];
    out.background_area += 1.0 - u[p];
  }
  if (background) {
    const size_t P = mask.size();
    std::vector<float> c(gt);
    for (int ch = 0; ch < 3; ++ch)
      for (size_t p = 0; p < P; ++p) c[ch * P + p] += (1.f - mask[p]) * background[ch];
    out.composite.resize(ctx, c.size());
    out.composite.write(q, c);
  }
  out.gt.resize(ctx, gt.size());
  out.mask.resize(ctx, mask.size());
  out.union_mask.resize(ctx, u.size());
  out.gt.write(q, gt);
  out.mask.write(q, mask);
  out.union_mask.write(q, u);
  out.host_mask = std::move(mask);
}

std::optional<double> masked_psnr(const std::vector<float>& pred, const std::vector<float>& gt,
                                  const std::vector<float>& mask) {
  const size_t P = mask.size();
  if (pred.size() != 3 * P || gt.size() != 3 * P)
    throw std::invalid_argument(
        fmt::format("masked_psnr: images of {} and {} floats for a mask of {}", pred.size(), gt.size(), P));
  double se = 0;
  size_t count = 0;
  for (size_t p = 0; p < P; ++p) {
    if (!(mask[p] > 0.5f)) continue;
    for (int c = 0; c < 3; ++c) {
      const double d = std::clamp(static_cast<double>(pred[c * P + p]), 0.0, 1.0) - gt[c * P + p];
      se += d * d;
    }
    count += 3;
  }
  if (count == 0) return std::nullopt;
  if (se == 0) return std::numeric_limits<double>::infinity();
  return 10.0 * std::log10(static_cast<double>(count) / se);
}

}  // namespace handsplat::train
