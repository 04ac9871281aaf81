// Host side of the image windows. Partners: kernels/loss/image_patch.cl,
// include/handsplat/ops/loss/image_patch.hpp.
#include "handsplat/ops/loss/image_patch.hpp"

#include <fmt/format.h>

#include <stdexcept>

#include "handsplat/ops/loss/image_checks.hpp"

namespace handsplat::ops {
namespace {

constexpr size_t kRowGroup = 8;

void check_window(const char* op, int height, int width, const PatchWindow& w) {
  if (w.size < 1 || w.x0 < 0 || w.y0 < 0 || w.x0 + w.size > width || w.y0 + w.size > height)
    throw std::invalid_argument(fmt::format(
        "{}: window at x0={} y0={} of size {}, expected size >= 1 and the window inside the {}x{} image (W x H)", op,
        w.x0, w.y0, w.size, width, height));
}

cl::NDRange window_range(int size, int channels) {
  return cl::NDRange(ocl::round_up((static_cast<size_t>(size) + 15) / 16, kRowGroup), size, channels);
}

}  // namespace

ImagePatch::ImagePatch(ocl::Context& ctx) : ctx_(ctx) {
  const auto program = ctx.program("loss/image_patch.cl");
  crop_ = ocl::Kernel(program, "image_patch_crop");
  add_ = ocl::Kernel(program, "image_patch_add");
}

void ImagePatch::crop(ocl::Queue& q, const ocl::DeviceBuffer<float>& image, int channels, int height, int width,
                      const PatchWindow& w, ocl::DeviceBuffer<float>& patch) {
  check_image("ImagePatch::crop", channels, height, width, {{"image", &image, true}});
  check_window("ImagePatch::crop", height, width, w);
  patch.resize(ctx_, static_cast<size_t>(channels) * w.size * w.size);
  crop_.args(cl_int(width), cl_int(height), cl_int(w.size), cl_int(w.x0), cl_int(w.y0), image.get(), patch.get());
  q.launch(crop_, window_range(w.size, channels), cl::NDRange(kRowGroup, 1, 1));
}

void ImagePatch::add(ocl::Queue& q, const ocl::DeviceBuffer<float>& v_patch, int channels, int height, int width,
                     const PatchWindow& w, ocl::DeviceBuffer<float>& v_image) {
  check_image("ImagePatch::add", channels, height, width, {{"v_image", &v_image, true}});
  check_window("ImagePatch::add", height, width, w);
  if (v_patch.size() != static_cast<size_t>(channels) * w.size * w.size)
    throw std::invalid_argument(fmt::format("ImagePatch::add: v_patch has {} floats, expected C*S*S = {}",
                                            v_patch.size(), static_cast<size_t>(channels) * w.size * w.size));
  add_.args(cl_int(width), cl_int(height), cl_int(w.size), cl_int(w.x0), cl_int(w.y0), v_patch.get(), v_image.get());
  q.launch(add_, window_range(w.size, channels), cl::NDRange(kRowGroup, 1, 1));
}

}  // namespace handsplat::ops
