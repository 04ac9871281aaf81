// The images the losses compare against, per frame: the RGB frame masked by one agent's mask (stage 1)
// or by the union of every agent's mask (stage 2), that mask and the union, as planar floats. Kept on
// the host as the decoded 8-bit frames and uploaded for the sampled frame only, so memory does not grow
// with the sequence length on the device. Partners: host/train/targets.cpp, io/sequence.hpp.
#pragma once

#include <optional>
#include <vector>

#include "handsplat/cl/buffer.hpp"
#include "handsplat/io/sequence.hpp"

namespace handsplat::train {

struct DeviceTargets {
  ocl::DeviceBuffer<float> gt;          // [3, H, W] image ⊙ mask, in [0, 1]
  ocl::DeviceBuffer<float> mask;        // [H, W] the agent's mask (stage 2: the union)
  ocl::DeviceBuffer<float> union_mask;  // [H, W] every present agent's mask
  ocl::DeviceBuffer<float> composite;   // [3, H, W] gt + (1 − mask)·b, when uploaded with a background
  std::vector<float> host_mask;         // [H, W] the mask on the host, where LPIPS's windows are drawn
  double mask_area = 0.0;               // Σ mask
  double background_area = 0.0;         // Σ (1 − union_mask)
};

class TargetImages {
 public:
  // Needs the frames' images and masks loaded. Throws std::invalid_argument naming the frame otherwise.
  explicit TargetImages(const io::Sequence& sequence);

  int width() const { return width_; }
  int height() const { return height_; }
  int frames() const { return static_cast<int>(frames_->size()); }

  // Host planes of frame t: gt for `agent` (nullopt: the union), its mask and the union. Pixels where
  // `exposed` (CV_8UC1 [H, W], train/occlusion_band.hpp) is set leave the union: background for the agent.
  void host_planes(int t, std::optional<io::Agent> agent, std::vector<float>& gt, std::vector<float>& mask,
                   std::vector<float>& union_mask, const cv::Mat* exposed = nullptr) const;
  // The same, uploaded (buffers resized as needed), with the areas; with a background colour b also
  // the frame composited over it outside the mask (out.composite), as the released code compares.
  void upload(const ocl::Context& ctx, ocl::Queue& q, int t, std::optional<io::Agent> agent, DeviceTargets& out,
              const float* background = nullptr, const cv::Mat* exposed = nullptr) const;

 private:
  const std::vector<io::SequenceFrame>* frames_;
  std::vector<io::Agent> agents_;
  int width_ = 0, height_ = 0;
};

// Peak signal-to-noise ratio (dB) of pred against gt ([3, H, W]) over the pixels where mask > 0.5:
// 10 log10(1 / MSE) over those pixels' channels; +inf for equal images, nullopt for an empty mask.
std::optional<double> masked_psnr(const std::vector<float>& pred, const std::vector<float>& gt,
                                  const std::vector<float>& mask);

}  // namespace handsplat::train
