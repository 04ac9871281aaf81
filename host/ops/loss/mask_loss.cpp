// Host side of the mask loss: one elementwise pass writing both terms and the gradient, then the
// two deterministic sums. Partners: kernels/loss/mask_loss.cl, include/handsplat/ops/loss/mask_loss.hpp.
#include "handsplat/ops/loss/mask_loss.hpp"

#include <fmt/format.h>

#include <stdexcept>

#include "handsplat/ops/loss/image_checks.hpp"

namespace handsplat::ops {
namespace {
constexpr size_t kRowGroup = 8;
constexpr size_t kGroup = 64;
}  // namespace

MaskLoss::MaskLoss(ocl::Context& ctx, const MaskLossOptions& options) : ctx_(ctx), options_(options), sum_(ctx) {
  const auto program = ctx.program("loss/mask_loss.cl");
  loss_ = ocl::Kernel(program, "mask_loss");
  union_ = ocl::Kernel(program, "mask_union");
}

MaskLossValue MaskLoss::forward_backward(ocl::Queue& q, const ocl::DeviceBuffer<float>& pred,
                                         const ocl::DeviceBuffer<float>& gt, const ocl::DeviceBuffer<float>& mask,
                                         const ocl::DeviceBuffer<float>& union_mask, int channels, int height, int width,
                                         ocl::DeviceBuffer<float>& grad) {
  check_image("MaskLoss", channels, height, width,
              {{"pred", &pred, true}, {"gt", &gt, true}, {"mask", &mask, false}, {"union_mask", &union_mask, false},
               {"grad", &grad, true}});
  MaskLossValue out;
  const size_t N = static_cast<size_t>(height) * width * channels;
  if (N == 0) return out;
  terms_.resize(ctx_, 2 * N);
  const double inv = 1.0 / static_cast<double>(N);
  loss_.args(cl_int(width), cl_int(height), cl_int(options_.norm == MaskNorm::kL2 ? 1 : 0),
             static_cast<float>(options_.in_mask_weight * inv), static_cast<float>(options_.background_weight * inv),
             pred.get(), gt.get(), mask.get(), union_mask.get(), terms_.get(), grad.get());
  q.launch(loss_, cl::NDRange(ocl::round_up((static_cast<size_t>(width) + 15) / 16, kRowGroup), height, channels),
           cl::NDRange(kRowGroup, 1, 1));
  out.in_mask = sum_.sum(q, terms_, 0, N) * inv;
  out.background = sum_.sum(q, terms_, N, N) * inv;
  out.total = options_.in_mask_weight * out.in_mask + options_.background_weight * out.background;
  return out;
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
