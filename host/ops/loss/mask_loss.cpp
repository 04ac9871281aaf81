// Host side of the mask loss: one elementwise pass writing both terms and the gradient, then the
// two deterministic sums. Partners: kernels/loss/mask_loss.cl, include/handsplat/ops/loss/mask_loss.hpp.
#include "handsplat/ops/loss/mask_loss.hpp"

#include <fmt/format.h>

#include <cmath>
#include <stdexcept>

#include "handsplat/ops/loss/image_checks.hpp"

namespace handsplat::ops {
namespace {
constexpr size_t kRowGroup = 8;
constexpr size_t kGroup = 64;
// One work-item per 16-pixel run of a row, per channel.
cl::NDRange row_range(int width, int height, int channels) {
  return cl::NDRange(ocl::round_up((static_cast<size_t>(width) + 15) / 16, kRowGroup), height, channels);
}
}  // namespace

MaskLoss::MaskLoss(ocl::Context& ctx, const MaskLossOptions& options) : ctx_(ctx), options_(options), sum_(ctx) {
  const auto program = ctx.program("loss/mask_loss.cl");
  loss_ = ocl::Kernel(program, "mask_loss");
  union_ = ocl::Kernel(program, "mask_union");
  composite_ = ocl::Kernel(program, "mask_composite");
  composite_vjp_ = ocl::Kernel(program, "mask_composite_vjp");
}

MaskLossValue MaskLoss::forward_backward(ocl::Queue& q, const ocl::DeviceBuffer<float>& pred,
                                         const ocl::DeviceBuffer<float>& gt, const ocl::DeviceBuffer<float>& mask,
                                         const ocl::DeviceBuffer<float>& union_mask, int channels, int height,
                                         int width, ocl::DeviceBuffer<float>& grad) {
  MaskTermScales s;
  s.in_weight = options_.in_mask_weight;
  s.background_weight = options_.background_weight;
  return forward_backward(q, pred, gt, mask, union_mask, channels, height, width, s, grad);
}

MaskLossValue MaskLoss::forward_backward(ocl::Queue& q, const ocl::DeviceBuffer<float>& pred,
                                         const ocl::DeviceBuffer<float>& gt, const ocl::DeviceBuffer<float>& mask,
                                         const ocl::DeviceBuffer<float>& union_mask, int channels, int height,
                                         int width, const MaskTermScales& s, ocl::DeviceBuffer<float>& grad) {
  check_image("MaskLoss", channels, height, width,
              {{"pred", &pred, true},
               {"gt", &gt, true},
               {"mask", &mask, false},
               {"union_mask", &union_mask, false},
               {"grad", &grad, true}});
  MaskLossValue out;
  const size_t N = static_cast<size_t>(height) * width * channels;
  if (N == 0) return out;
  terms_.resize(ctx_, 2 * N);
  const double inv = 1.0 / static_cast<double>(N);
  const double n_in = s.in_norm > 0 ? s.in_norm : inv, n_bg = s.background_norm > 0 ? s.background_norm : inv;
  if (!std::isfinite(n_in) || !std::isfinite(n_bg) || !std::isfinite(s.in_weight) ||
      !std::isfinite(s.background_weight))
    throw std::invalid_argument(
        fmt::format("MaskLoss: non-finite weight or normaliser (in {} x {}, background {} x {})", s.in_weight, n_in,
                    s.background_weight, n_bg));
  loss_.args(cl_int(width), cl_int(height), cl_int(options_.norm == MaskNorm::kL2 ? 1 : 0),
             static_cast<float>(s.in_weight * n_in), static_cast<float>(s.background_weight * n_bg), s.background[0],
             s.background[1], s.background[2], pred.get(), gt.get(), mask.get(), union_mask.get(), terms_.get(),
             grad.get());
  q.launch(loss_, row_range(width, height, channels), cl::NDRange(kRowGroup, 1, 1));
  out.in_mask = sum_.sum(q, terms_, 0, N) * n_in;
  out.background = sum_.sum(q, terms_, N, N) * n_bg;
  out.total = s.in_weight * out.in_mask + s.background_weight * out.background;
  return out;
}

void MaskLoss::composite(ocl::Queue& q, const ocl::DeviceBuffer<float>& x, const ocl::DeviceBuffer<float>& mask,
                         const float background[3], int channels, int height, int width,
                         ocl::DeviceBuffer<float>& out) {
  check_image("MaskLoss::composite", channels, height, width, {{"x", &x, true}, {"mask", &mask, false}});
  const size_t N = static_cast<size_t>(height) * width * channels;
  out.resize(ctx_, N);
  if (N == 0) return;
  composite_.args(cl_int(width), cl_int(height), background[0], background[1], background[2], x.get(), mask.get(),
                  out.get());
  q.launch(composite_, row_range(width, height, channels), cl::NDRange(kRowGroup, 1, 1));
}

void MaskLoss::composite_vjp(ocl::Queue& q, const ocl::DeviceBuffer<float>& v_out, const ocl::DeviceBuffer<float>& mask,
                             int channels, int height, int width, ocl::DeviceBuffer<float>& v_x) {
  check_image("MaskLoss::composite_vjp", channels, height, width,
              {{"v_out", &v_out, true}, {"mask", &mask, false}, {"v_x", &v_x, true}});
  if (static_cast<size_t>(height) * width * channels == 0) return;
  composite_vjp_.args(cl_int(width), cl_int(height), v_out.get(), mask.get(), v_x.get());
  q.launch(composite_vjp_, row_range(width, height, channels), cl::NDRange(kRowGroup, 1, 1));
}

void MaskLoss::mask_union(ocl::Queue& q, const ocl::DeviceBuffer<float>& masks, int agents, int height, int width,
                          ocl::DeviceBuffer<float>& union_mask) {
  const size_t P = static_cast<size_t>(height) * width;
  if (agents < 1 || height < 0 || width < 0 || masks.size() != P * agents)
    throw std::invalid_argument(fmt::format("MaskLoss::mask_union: masks has {} floats, expected agents*H*W = {}*{}*{}",
                                            masks.size(), agents, height, width));
  union_mask.resize(ctx_, P);
  union_.args(static_cast<cl_uint>(P), static_cast<cl_uint>(agents), masks.get(), union_mask.get());
  q.launch(union_, cl::NDRange(ocl::round_up((P + 15) / 16, kGroup)), cl::NDRange(kGroup));
}

}  // namespace handsplat::ops
