// ImageTerms: one implementation of the comparison both stages make. Partners:
// include/handsplat/train/image_terms.hpp.
#include "handsplat/train/image_terms.hpp"

#include <vector>

#include "handsplat/train/lpips_patches.hpp"
#include "handsplat/train/run_state.hpp"

namespace handsplat::train {

ImageTermValues& ImageTermValues::operator+=(const ImageTermValues& o) {
  ssim += o.ssim;
  vgg += o.vgg;
  mask += o.mask;
  silhouette += o.silhouette;
  return *this;
}

namespace {

ops::MaskLossOptions options_of(const LossWeights& w) {
  ops::MaskLossOptions o;
  o.in_mask_weight = static_cast<float>(w.mask_in);
  o.background_weight = static_cast<float>(w.mask_background);
  return o;
}

}  // namespace

ImageTerms::ImageTerms(ocl::Context& ctx, ocl::Queue& q, ImageComparison comparison, const vgg::LpipsWeights* lpips)
    : ctx_(ctx), cmp_(std::move(comparison)), ssim_(ctx), mask_(ctx, options_of(cmp_.weights)), patch_(ctx) {
  if (lpips && cmp_.weights.vgg > 0) lpips_.emplace(ctx, q, *lpips);
}

std::array<float, 3> ImageTerms::background(uint64_t seed, int stage, int agent, int iteration, int slot) const {
  std::array<float, 3> b{0.f, 0.f, 0.f};
  if (cmp_.background == "random")
    for (int c = 0; c < 3; ++c)
      b[c] = static_cast<float>(sample_unit(seed, stage, agent, iteration, kBackgroundSlot + 3 * slot + c));
  return b;
}

std::optional<std::vector<ops::PatchWindow>> ImageTerms::lpips_windows(const DeviceTargets& targets, uint64_t seed,
                                                                       int stage, int agent, int iteration, int slot,
                                                                       int H, int W) const {
  if (!lpips_ || cmp_.lpips.patches == 0) return std::nullopt;
  const int base = kLpipsPatchSlot + slot * (1 + 2 * kMaxLpipsPatches);
  return draw_lpips_patches(targets.host_mask, H, W, cmp_.lpips,
                            [&](int k) { return sample_unit(seed, stage, agent, iteration, base + k); });
}

double ImageTerms::lpips_term(ocl::Queue& q, const ocl::DeviceBuffer<float>& pred,
                              const ocl::DeviceBuffer<float>& target,
                              const std::optional<std::vector<ops::PatchWindow>>& windows, int H, int W, double weight,
                              ocl::DeviceBuffer<float>& v_pred) {
  if (!windows) {
    const double value = lpips_->forward(q, pred, target, H, W);
    lpips_->backward(q, static_cast<float>(weight), v_pred, true);
    return value;
  }
  // The mean over the windows (the released code's .mean() over its batch of patches).
  double sum = 0;
  const double share = windows->empty() ? 0.0 : 1.0 / static_cast<double>(windows->size());
  for (const ops::PatchWindow& w : *windows) {
    patch_.crop(q, pred, 3, H, W, w, pred_patch_);
    patch_.crop(q, target, 3, H, W, w, target_patch_);
    sum += lpips_->forward(q, pred_patch_, target_patch_, w.size, w.size);
    v_patch_.resize(ctx_, pred_patch_.size());
    lpips_->backward(q, static_cast<float>(weight * share), v_patch_, false);
    patch_.add(q, v_patch_, 3, H, W, w, v_pred);
  }
  return sum * share;
}

ImageTermValues ImageTerms::evaluate(ocl::Queue& q, const ops::RasterFrame& frame, const DeviceTargets& targets,
                                     const std::array<float, 3>& background,
                                     const std::optional<std::vector<ops::PatchWindow>>& lpips_windows, int H, int W,
                                     ocl::DeviceBuffer<float>& v_color, ocl::DeviceBuffer<float>& v_alpha) {
  const LossWeights& w = cmp_.weights;
  const size_t P = static_cast<size_t>(H) * W;
  ImageTermValues out;
  if (!cmp_.released()) {
    out.ssim =
        ssim_.forward_backward(q, frame.color, targets.gt, targets.mask, 3, H, W, static_cast<float>(w.ssim), v_color);
    if (lpips_) out.vgg = lpips_term(q, frame.color, targets.gt, lpips_windows, H, W, w.vgg, v_color);
  } else if (w.ssim > 0 || lpips_) {
    // SSIM and LPIPS of the render inside the mask over b against the frame likewise: the released
    // code's whole-image SSIM scaled by the mask's share of the image ("mask"), or the masked SSIM
    // ("image"); their gradients reach the render through the composite's vjp.
    mask_.composite(q, frame.color, targets.mask, background.data(), 3, H, W, composite_);
    v_composite_.resize(ctx_, 3 * P);
    v_composite_.fill(q, 0.f);
    if (w.ssim > 0) {
      const bool per_area = cmp_.per_area();
      if (per_area && ones_.size() != P) ones_ = ocl::DeviceBuffer<float>(ctx_, q, std::vector<float>(P, 1.f));
      const double scale = per_area ? targets.mask_area / static_cast<double>(P) : 1.0;
      out.ssim = scale * ssim_.forward_backward(q, composite_, targets.composite, per_area ? ones_ : targets.mask, 3, H,
                                                W, static_cast<float>(w.ssim * scale), v_composite_);
    }
    if (lpips_) out.vgg = lpips_term(q, composite_, targets.composite, lpips_windows, H, W, w.vgg, v_composite_);
    mask_.composite_vjp(q, v_composite_, targets.mask, 3, H, W, v_color);
  }

  ops::MaskTermScales scales;
  scales.in_weight = w.mask_in;
  scales.background_weight = w.mask_background;
  std::copy(background.begin(), background.end(), scales.background);
  if (cmp_.per_area()) {
    // The released code's l1_loss: Σ over channels and pixels divided by the area in pixels.
    scales.in_norm = targets.mask_area > 0 ? 1.0 / targets.mask_area : 0.0;
    scales.background_norm = targets.background_area > 0 ? 1.0 / targets.background_area : 0.0;
    if (targets.mask_area <= 0) scales.in_weight = 0;
    if (targets.background_area <= 0) scales.background_weight = 0;
  }
  out.mask =
      mask_.forward_backward(q, frame.color, targets.gt, targets.mask, targets.union_mask, 3, H, W, scales, v_color)
          .total;

  if (has_silhouette()) {
    // α against the mask: Σ m(1 − α)/Σm + Σ (1 − u)α/Σ(1 − u), the mask loss on one channel with the
    // mask as its own target.
    ops::MaskTermScales sil;
    sil.in_weight = targets.mask_area > 0 ? w.silhouette : 0.0;
    sil.background_weight = targets.background_area > 0 ? w.silhouette : 0.0;
    sil.in_norm = targets.mask_area > 0 ? 1.0 / targets.mask_area : 1.0;
    sil.background_norm = targets.background_area > 0 ? 1.0 / targets.background_area : 1.0;
    out.silhouette =
        mask_.forward_backward(q, frame.alpha, targets.mask, targets.mask, targets.union_mask, 1, H, W, sil, v_alpha)
            .total;
  }
  return out;
}

void ImageTerms::report(const ImageTermValues& v, double scale, ops::LossReport& report) const {
  const LossWeights& w = cmp_.weights;
  if (!cmp_.released() || w.ssim > 0) report.add("ssim", v.ssim * scale, w.ssim);
  if (lpips_) report.add("vgg", v.vgg * scale, w.vgg);
  report.add("mask", v.mask * scale, 1.0);
  if (has_silhouette()) report.add("silhouette", v.silhouette * scale, 1.0);
}

}  // namespace handsplat::train
