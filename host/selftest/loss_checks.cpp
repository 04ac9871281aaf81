// Selftest rows of the image losses: masked SSIM, the mask loss and LPIPS (random weights on the
// VGG layout, so no weight file is needed), value and gradient against host/ref/, on the sizes of
// tests/ops/test_loss_{ssim,mask,lpips}.cpp.
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "checks.hpp"
#include "handsplat/ops/loss/lpips.hpp"
#include "handsplat/ops/loss/mask_loss.hpp"
#include "handsplat/ops/loss/ssim.hpp"
#include "handsplat/ref/loss/losses.hpp"
#include "handsplat/ref/nn/vgg.hpp"
#include "handsplat/ref/random_inputs.hpp"

namespace handsplat::selftest {
namespace {

using ref::uniform;

using ref::random_mask;

void ssim_case(CheckContext& c, int C, int H, int W, unsigned seed) {
  const size_t P = static_cast<size_t>(H) * W;
  const auto x = uniform(C * P, seed), y = uniform(C * P, seed + 1), m = random_mask(P, seed + 2, 0.5);
  std::vector<float> grad;
  const double got = c.device([&] {
    ocl::DeviceBuffer<float> dx(c.ctx, c.queue, x), dy(c.ctx, c.queue, y), dm(c.ctx, c.queue, m), dg(c.ctx, C * P);
    dg.fill(c.queue, 0.f);
    ops::SsimLoss loss(c.ctx);
    const double v = loss.forward_backward(c.queue, dx, dy, dm, C, H, W, 1.f, dg);
    grad = dg.read(c.queue);
    return v;
  });
  const auto want = ref::ssim_loss(to_double(x), to_double(y), to_double(m), C, H, W);
  c.compare.scalar(got, want.value, ref::tol::kSsimValueAtol, "value", fmt::format("{:g}", ref::tol::kSsimValueAtol));
  c.compare.scaled_to_max(grad, want.grad, ref::tol::kSsimGrad, "grad");
}

void mask_case(CheckContext& c, int C, int H, int W, ops::MaskNorm norm, unsigned seed) {
  const size_t P = static_cast<size_t>(H) * W;
  const auto x = uniform(C * P, seed), y = uniform(C * P, seed + 1);
  const auto m = random_mask(P, seed + 2, 0.4), u = random_mask(P, seed + 3, 0.7);
  std::vector<float> grad;
  const ops::MaskLossValue got = c.device([&] {
    ocl::DeviceBuffer<float> dx(c.ctx, c.queue, x), dy(c.ctx, c.queue, y), dm(c.ctx, c.queue, m), du(c.ctx, c.queue, u),
        dg(c.ctx, C * P);
    dg.fill(c.queue, 0.f);
    ops::MaskLossOptions opt;
    opt.norm = norm;
    ops::MaskLoss loss(c.ctx, opt);
    const auto v = loss.forward_backward(c.queue, dx, dy, dm, du, C, H, W, dg);
    grad = dg.read(c.queue);
    return v;
  });
  const auto want = ref::mask_loss(to_double(x), to_double(y), to_double(m), to_double(u), C, H, W,
                                   norm == ops::MaskNorm::kL2, 1.3, 10.0);
  const auto t = ref::tol::kMaskValue;
  const std::string f = fmt::format("{:g} + {:g}·|ref|", t.atol, t.rtol);
  c.compare.scalar(got.in_mask, want.in_mask, t.atol + t.rtol * std::abs(want.in_mask), "in_mask", f);
  c.compare.scalar(got.background, want.background, t.atol + t.rtol * std::abs(want.background), "background", f);
  c.compare.scalar(got.total, want.total, t.atol + t.rtol * std::abs(want.total), "total", f);
  c.compare.elementwise(grad, want.grad, {ref::tol::kMaskGradAtol, 0.0}, "grad");
}

std::vector<double> random_image(size_t n, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<double> v(n);
  for (auto& x : v) x = static_cast<float>(u(rng));  // float-representable: the device sees the same image
  return v;
}

void lpips_case(CheckContext& c, const ref::nn::VggConfig& config, int h, int w, uint32_t seed) {
  const auto wt = ref::nn::random_lpips_weights(config, seed + 20);
  const auto pred = random_image(3 * h * w, seed), target = random_image(3 * h * w, seed + 1);
  std::vector<float> gv;
  const double got = c.device([&] {
    const std::vector<float> pf(pred.begin(), pred.end()), tf(target.begin(), target.end());
    ocl::DeviceBuffer<float> dp(c.ctx, c.queue, pf), dt(c.ctx, c.queue, tf), v;
    ops::Lpips lp(c.ctx, c.queue, wt);
    const double value = lp.forward(c.queue, dp, dt, h, w);
    lp.backward(c.queue, 0.5f, v);
    gv = v.read(c.queue);
    return value;
  });
  const double want = ref::nn::lpips_forward(wt, pred, target, h, w);
  const auto t = ref::tol::kLpipsValue;
  c.compare.scalar(got, want, t.atol + t.rtol * std::abs(want), "value",
                   fmt::format("{:g} + {:g}·|ref|", t.atol, t.rtol));
  c.compare.scaled_to_max(gv, ref::nn::lpips_backward(wt, pred, target, h, w, 0.5), ref::tol::kLpipsGrad, "v_pred");
}

}  // namespace

void check_ssim(CheckContext& c) {
  ssim_case(c, 3, 29, 37, 20);  // not multiples of the 16-lane row blocks
  c.row.cases = "3x29x37, random mask";
  if (c.quick) return;
  ssim_case(c, 3, 9, 13, 10);
  ssim_case(c, 1, 1, 1, 30);
  c.row.cases += "; 3x9x13; 1x1x1";
}

void check_mask_loss(CheckContext& c) {
  mask_case(c, 3, 29, 37, ops::MaskNorm::kL1, 20);
  c.row.cases = "3x29x37 L1";
  if (c.quick) return;
  mask_case(c, 3, 29, 37, ops::MaskNorm::kL2, 40);
  mask_case(c, 1, 1, 1, ops::MaskNorm::kL1, 60);
  c.row.cases += "; L2; 1x1x1";
}

void check_lpips(CheckContext& c) {
  // A reduced VGG (the layer layout of LPIPS with fewer channels): every block down to 2x2.
  ref::nn::VggConfig reduced;
  reduced.blocks = {{8, 8}, {12, 12}, {16, 16, 16}, {16, 16, 16}, {24, 24, 24}};
  lpips_case(c, reduced, c.quick ? 16 : 32, c.quick ? 16 : 32, 1);
  c.row.cases = c.quick ? "reduced VGG 16x16" : "reduced VGG 32x32";
  if (c.quick) return;
  lpips_case(c, reduced, 13, 11, 2);  // the last block is empty
  lpips_case(c, ref::nn::VggConfig::vgg16(), 16, 16, 5);
  c.row.cases += "; 13x11; VGG16 widths 16x16";
}

}  // namespace handsplat::selftest
