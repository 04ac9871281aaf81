// The image terms both stages share: L_basic's SSIM and LPIPS, the mask loss (seed paper eq. 5) and
// the explicit alpha silhouette, evaluated on one rendered frame against its targets, with their
// gradients dL/dcolor and dL/dα. Stage 1 compares one agent with the frame inside its own mask, stage 2
// every agent with the frame inside their union; both compare in one of two ways, so the stages cannot
// drift apart in how they see an image:
//   "black"/"image": the paper's wording, render over black against the masked frame, every term a
//     mean over the image (the original comparison, kept bit for bit);
//   anything else: the released code's, render and frame composited over the same background colour
//     (random per iteration), SSIM and LPIPS on the composites, and with "mask" normalisation the
//     in-mask L1 over the mask's area, the background term over the background's, SSIM scaled by the
//     mask's share of the image.
// LPIPS compares the whole frame, or with lpips.patches > 0 the mean over a few windows drawn inside
// the mask (train/lpips_patches.hpp), as the released code does.
// Partners: host/train/image_terms.cpp, single_stage.cpp, joint_stage.cpp, docs/losses.md.
#pragma once

#include <array>
#include <optional>
#include <string>
#include <vector>

#include "handsplat/ops/loss/image_patch.hpp"
#include "handsplat/ops/loss/loss_report.hpp"
#include "handsplat/ops/loss/lpips.hpp"
#include "handsplat/ops/loss/mask_loss.hpp"
#include "handsplat/ops/loss/ssim.hpp"
#include "handsplat/ops/raster/rasterizer.hpp"
#include "handsplat/train/config.hpp"
#include "handsplat/train/targets.hpp"

namespace handsplat::train {

// How a stage compares its render with the frame (single.* or joint.* of the configuration).
struct ImageComparison {
  std::string background = "black";          // "black" or "random"
  std::string loss_normalization = "image";  // "image" or "mask"
  LossWeights weights;
  LpipsPatchConfig lpips;  // where LPIPS compares: the whole frame (0 patches) or windows in the mask

  // Anything but the paper's wording composites both images over the background.
  bool released() const { return background != "black" || loss_normalization != "image"; }
  bool per_area() const { return loss_normalization == "mask"; }
};

// The terms' values on one frame (unweighted, as the report lists them; SSIM includes the mask's share).
struct ImageTermValues {
  double ssim = 0, vgg = 0, mask = 0, silhouette = 0;
  ImageTermValues& operator+=(const ImageTermValues& o);
};

class ImageTerms {
 public:
  // lpips: the converted VGG weights, or null (the term is then off, as when its weight is 0).
  ImageTerms(ocl::Context& ctx, ocl::Queue& q, ImageComparison comparison, const vgg::LpipsWeights* lpips);

  const ImageComparison& comparison() const { return cmp_; }
  // The colour behind render and target: black, or for "random" a uniform colour from the run's
  // counter hash (stage, agent, iteration, slot), so results do not depend on thread scheduling.
  std::array<float, 3> background(uint64_t seed, int stage, int agent, int iteration, int slot) const;

  // LPIPS's windows for one evaluation against targets, drawn from the same hash as the background
  // (slots kLpipsPatchSlot + ...): nullopt for the whole frame (lpips.patches 0, or no LPIPS weights), an
  // empty list where the mask is empty (the term is then 0).
  std::optional<std::vector<ops::PatchWindow>> lpips_windows(const DeviceTargets& targets, uint64_t seed, int stage,
                                                             int agent, int iteration, int slot, int height,
                                                             int width) const;

  bool has_vgg() const { return lpips_.has_value(); }
  bool has_silhouette() const { return cmp_.weights.silhouette > 0; }

  // The terms of one frame, their gradients added into v_color ([3, H, W]) and, with the silhouette
  // term on, into v_alpha ([H, W]); both must be sized and zeroed by the caller. targets must have been
  // uploaded with the same background (TargetImages::upload) when released().
  // lpips_windows: as lpips_windows() returned for these targets.
  ImageTermValues evaluate(ocl::Queue& q, const ops::RasterFrame& frame, const DeviceTargets& targets,
                           const std::array<float, 3>& background,
                           const std::optional<std::vector<ops::PatchWindow>>& lpips_windows, int height, int width,
                           ocl::DeviceBuffer<float>& v_color, ocl::DeviceBuffer<float>& v_alpha);
  // Adds values (scaled, e.g. 1/B for a batch mean) to report under "ssim", "vgg", "mask", "silhouette".
  void report(const ImageTermValues& values, double scale, ops::LossReport& report) const;

 private:
  ocl::Context& ctx_;
  ImageComparison cmp_;
  ops::SsimLoss ssim_;
  ops::MaskLoss mask_;
  // LPIPS of pred against target ([3, H, W]) over the windows (or the whole frame), its gradient times
  // weight added into v_pred.
  double lpips_term(ocl::Queue& q, const ocl::DeviceBuffer<float>& pred, const ocl::DeviceBuffer<float>& target,
                    const std::optional<std::vector<ops::PatchWindow>>& windows, int height, int width, double weight,
                    ocl::DeviceBuffer<float>& v_pred);

  std::optional<ops::Lpips> lpips_;
  ops::ImagePatch patch_;
  ocl::DeviceBuffer<float> pred_patch_, target_patch_, v_patch_;  // [3, S, S] one window of each, its gradient
  ocl::DeviceBuffer<float> composite_;    // [3, H, W] the render over the background, as the target is composited
  ocl::DeviceBuffer<float> v_composite_;  // [3, H, W] dL/d(composite)
  ocl::DeviceBuffer<float> ones_;         // [H, W] all ones: the SSIM weight over the whole image
};

}  // namespace handsplat::train
