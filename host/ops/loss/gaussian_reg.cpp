// Host side of L_color and L_scale: chunked partial sums on the device, folded here in double; the
// gradients by color_grad and util/axpy.cl. Partners: kernels/loss/gaussian_reg.cl, kernels/optim/reduce.cl.
#include "handsplat/ops/loss/gaussian_reg.hpp"

#include <fmt/format.h>

#include <stdexcept>
#include <vector>

namespace handsplat::ops {
namespace {
constexpr size_t kChunk = 256;  // Gaussians per partial sum
constexpr size_t kGroup = 64;
constexpr int kMaxChannels = 64;
}  // namespace

GaussianReg::GaussianReg(ocl::Context& ctx) : ctx_(ctx), sum_(ctx) {
  const auto program = ctx.program("loss/gaussian_reg.cl");
  channel_sums_ = ocl::Kernel(program, "color_channel_sums");
  abs_sums_ = ocl::Kernel(program, "color_abs_sums");
  color_grad_ = ocl::Kernel(program, "color_grad");
  axpy_ = ocl::Kernel(ctx.program("util/axpy.cl"), "axpy");
}

double GaussianReg::color_loss(ocl::Queue& q, const ocl::DeviceBuffer<float>& colors, size_t n, int channels,
                               float weight, ocl::DeviceBuffer<float>& grad) {
  if (channels < 1 || channels > kMaxChannels)
    throw std::invalid_argument(
        fmt::format("GaussianReg::color_loss: {} channels, expected 1..{}", channels, kMaxChannels));
  const size_t C = static_cast<size_t>(channels);
  if (colors.size() != n * C || grad.size() != n * C)
    throw std::invalid_argument(
        fmt::format("GaussianReg::color_loss: colors has {} and grad {} floats, expected n*C = {}", colors.size(),
                    grad.size(), n * C));
  if (n == 0) return 0.0;
  const size_t chunks = (n + kChunk - 1) / kChunk;
  partials_.resize(ctx_, chunks * C * 2);
  mean_.resize(ctx_, C);
  mean_sign_.resize(ctx_, C);
  const cl::NDRange global(ocl::round_up(chunks, 16), C), local(16, 1);
  channel_sums_.args(static_cast<cl_uint>(n), static_cast<cl_uint>(C), static_cast<cl_uint>(kChunk), colors.get(),
                     partials_.get());
  q.launch(channel_sums_, global, local);
  std::vector<float> part(chunks * C * 2);
  ocl::guarded(
      [&] { q.get().enqueueReadBuffer(partials_.get(), CL_TRUE, 0, chunks * C * sizeof(float), part.data()); });
  std::vector<float> mean(C, 0.f);
  for (size_t k = 0; k < C; ++k) {
    double s = 0.0;
    for (size_t ch = 0; ch < chunks; ++ch) s += part[ch * C + k];
    mean[k] = static_cast<float>(s / static_cast<double>(n));
  }
  mean_.write(q, mean);
  abs_sums_.args(static_cast<cl_uint>(n), static_cast<cl_uint>(C), static_cast<cl_uint>(kChunk), colors.get(),
                 mean_.get(), partials_.get());
  q.launch(abs_sums_, global, local);
  ocl::guarded(
      [&] { q.get().enqueueReadBuffer(partials_.get(), CL_TRUE, 0, chunks * C * 2 * sizeof(float), part.data()); });
  double abs_total = 0.0;
  std::vector<float> mean_sign(C);
  for (size_t k = 0; k < C; ++k) {
    double s = 0.0;
    for (size_t ch = 0; ch < chunks; ++ch) {
      abs_total += part[(ch * C + k) * 2];
      s += part[(ch * C + k) * 2 + 1];
    }
    mean_sign[k] = static_cast<float>(s / static_cast<double>(n));
  }
  mean_sign_.write(q, mean_sign);
  const double inv = 1.0 / static_cast<double>(n * C);
  color_grad_.args(static_cast<cl_uint>(n), static_cast<cl_uint>(C), static_cast<float>(weight * inv), colors.get(),
                   mean_.get(), mean_sign_.get(), grad.get());
  q.launch(color_grad_, cl::NDRange(ocl::round_up(n * C, kGroup)), cl::NDRange(kGroup));
  return abs_total * inv;
}

double GaussianReg::scale_loss(ocl::Queue& q, const ocl::DeviceBuffer<float>& scales, size_t n, float weight,
                               ocl::DeviceBuffer<float>& grad) {
  if (scales.size() != n * 3 || grad.size() != n * 3)
    throw std::invalid_argument(
        fmt::format("GaussianReg::scale_loss: scales has {} and grad {} floats, expected n*3 = {}", scales.size(),
                    grad.size(), n * 3));
  if (n == 0) return 0.0;
  const double inv = 1.0 / static_cast<double>(n * 3);
  const double value = sum_.sum_squares(q, scales, 0, n * 3) * inv;
  axpy_.args(static_cast<cl_uint>(n * 3), static_cast<float>(2.0 * weight * inv), scales.get(), grad.get());
  q.launch(axpy_, cl::NDRange(ocl::round_up((n * 3 + 15) / 16, kGroup)), cl::NDRange(kGroup));
  return value;
}

}  // namespace handsplat::ops
