// Host side of the masked SSIM loss: five moment planes per channel through the separable window,
// the SSIM map and its vjp coefficients, the same window over the coefficients, then the gradient.
// Partners: kernels/loss/ssim.cl, include/handsplat/ops/loss/ssim.hpp, docs/losses.md.
#include "handsplat/ops/loss/ssim.hpp"

#include <fmt/format.h>

#include <cmath>
#include <stdexcept>

#include "handsplat/ops/loss/image_checks.hpp"

namespace handsplat::ops {
namespace {
constexpr size_t kRowGroup = 8;  // work-items (row blocks of 16 pixels) per group along x
}

SsimLoss::SsimLoss(ocl::Context& ctx, const SsimOptions& options) : ctx_(ctx), options_(options), sum_(ctx) {
  const auto program = ctx.program("loss/ssim.cl");
  products_ = ocl::Kernel(program, "ssim_products");
  blur_h_ = ocl::Kernel(program, "ssim_blur_h");
  blur_v_ = ocl::Kernel(program, "ssim_blur_v");
  map_ = ocl::Kernel(program, "ssim_map");
  grad_ = ocl::Kernel(program, "ssim_grad");
  std::vector<float> w(11);
  double total = 0.0;
  for (int i = 0; i < 11; ++i) total += std::exp(-(i - 5.0) * (i - 5.0) / (2.0 * options.sigma * options.sigma));
  for (int i = 0; i < 11; ++i)
    w[i] = static_cast<float>(std::exp(-(i - 5.0) * (i - 5.0) / (2.0 * options.sigma * options.sigma)) / total);
  auto q = ctx.make_queue();
  window_ = ocl::DeviceBuffer<float>(ctx, q, w, CL_MEM_READ_ONLY);
}

double SsimLoss::forward_backward(ocl::Queue& q, const ocl::DeviceBuffer<float>& pred,
                                  const ocl::DeviceBuffer<float>& gt, const ocl::DeviceBuffer<float>& mask,
                                  int channels, int height, int width, float weight, ocl::DeviceBuffer<float>& grad) {
  check_image("SsimLoss", channels, height, width,
              {{"pred", &pred, true}, {"gt", &gt, true}, {"mask", &mask, false}, {"grad", &grad, true}});
  const size_t P = static_cast<size_t>(height) * width, N = P * channels;
  if (N == 0) return 0.0;
  const double msum = sum_.sum(q, mask, 0, P);
  if (!(msum > 0.0)) return 0.0;
  stack_.resize(ctx_, 5 * N);
  tmp_.resize(ctx_, 5 * N);
  val_.resize(ctx_, N);
  coef_.resize(ctx_, 3 * N);
  const size_t bx = ocl::round_up((static_cast<size_t>(width) + 15) / 16, kRowGroup);
  const cl::NDRange local(kRowGroup, 1, 1);
  auto range = [&](size_t planes) { return cl::NDRange(bx, static_cast<size_t>(height), planes); };
  const cl_int W = width, H = height;
  auto blur = [&](ocl::DeviceBuffer<float>& planes_buf, size_t planes) {
    blur_h_.args(W, H, window_.get(), planes_buf.get(), tmp_.get());
    q.launch(blur_h_, range(planes), local);
    blur_v_.args(W, H, window_.get(), tmp_.get(), planes_buf.get());
    q.launch(blur_v_, range(planes), local);
  };
  products_.args(W, H, pred.get(), gt.get(), stack_.get());
  q.launch(products_, range(channels), local);
  blur(stack_, 5 * static_cast<size_t>(channels));
  const float gscale = static_cast<float>(-1.0 / (channels * msum));
  map_.args(W, H, static_cast<float>(options_.c1), static_cast<float>(options_.c2), gscale, stack_.get(), mask.get(),
            val_.get(), coef_.get());
  q.launch(map_, range(channels), local);
  blur(coef_, 3 * static_cast<size_t>(channels));
  grad_.args(W, H, weight, pred.get(), gt.get(), coef_.get(), grad.get());
  q.launch(grad_, range(channels), local);
  return 1.0 - sum_.sum(q, val_, 0, N) / (channels * msum);
}

}  // namespace handsplat::ops
