// Square windows of a planar [C, H, W] image on the device, and the vjp of taking one: the released
// code compares LPIPS on a few windows inside the agent's mask (train/lpips_patches.hpp chooses them).
// Partners: kernels/loss/image_patch.cl, host/ref/loss/losses.cpp (image_patch), tests/ops/test_image_patch.cpp.
#pragma once

#include "handsplat/cl/buffer.hpp"

namespace handsplat::ops {

// The top-left pixel of a size x size window; the window must lie inside the image.
struct PatchWindow {
  int x0 = 0, y0 = 0, size = 0;
};

class ImagePatch {
 public:
  explicit ImagePatch(ocl::Context& ctx);

  // patch = image[:, y0 : y0 + S, x0 : x0 + S], resized to [C, S, S]. Throws std::invalid_argument naming
  // the window and the image when the window leaves the image or a buffer has the wrong size.
  void crop(ocl::Queue& q, const ocl::DeviceBuffer<float>& image, int channels, int height, int width,
            const PatchWindow& window, ocl::DeviceBuffer<float>& patch);
  // v_image[:, y0 : y0 + S, x0 : x0 + S] += v_patch, the vjp of crop.
  void add(ocl::Queue& q, const ocl::DeviceBuffer<float>& v_patch, int channels, int height, int width,
           const PatchWindow& window, ocl::DeviceBuffer<float>& v_image);

 private:
  ocl::Context& ctx_;
  ocl::Kernel crop_, add_;
};

}  // namespace handsplat::ops
