// Host side of the device LPIPS (ops/loss/lpips.hpp): scaling layer, VGG trunk through
// ops/nn/layers.hpp, per-block distances (kernels/loss/lpips.cl) and the reverse pass.
// Checked against ref/nn/vgg.hpp by tests/ops/test_loss_lpips.cpp.
#include "handsplat/ops/loss/lpips.hpp"

#include <fmt/format.h>

#include <stdexcept>

namespace handsplat::ops {

namespace {
constexpr size_t kWg = 64;  // HANDSPLAT_WG default in kernels/common/defs.clh (lpips_layer_forward's scratch)

ocl::DeviceBuffer<float> upload(ocl::Context& ctx, ocl::Queue& q, const std::vector<float>& v) {
  return ocl::DeviceBuffer<float>(ctx, q, std::span<const float>(v), CL_MEM_READ_ONLY);
}
}  // namespace

Lpips::Lpips(ocl::Context& ctx, ocl::Queue& q, const vgg::LpipsWeights& weights, const nn::NnOptions& options)
    : ctx_(ctx), layers_(ctx, options), config_(weights.config) {
  weights.validate();
  for (const auto& p : weights.convs) convs_.push_back(layers_.upload_conv(q, p));
  blocks_.resize(config_.blocks.size());
  for (size_t l = 0; l < blocks_.size(); ++l) {
    blocks_[l].c = config_.blocks[l].back();
    blocks_[l].outs.resize(config_.blocks[l].size());
    blocks_[l].lin = upload(ctx, q, weights.lins[l]);
  }
  std::vector<float> fs(3), fb(3), bs(3), z(3, 0.f);
  for (int c = 0; c < 3; ++c) {
    // (2x - 1 - shift) / scale as x * a + b.
    fs[c] = static_cast<float>(2.0 / vgg::kLpipsScale[c]);
    fb[c] = static_cast<float>((-1.0 - vgg::kLpipsShift[c]) / vgg::kLpipsScale[c]);
    bs[c] = fs[c];
  }
  fwd_scale_ = upload(ctx, q, fs);
  fwd_shift_ = upload(ctx, q, fb);
  bwd_scale_ = upload(ctx, q, bs);
  zero3_ = upload(ctx, q, z);
  const cl::Program prog = ctx.program("loss/lpips.cl");
  layer_fwd_ = ocl::Kernel(prog, "lpips_layer_forward");
  layer_bwd_ = ocl::Kernel(prog, "lpips_layer_backward");
}

double Lpips::trunk_flops(const vgg::VggConfig& config, int h, int w) {
  double flops = 0.0;
  int cin = config.in_channels;
  for (size_t l = 0; l < config.blocks.size(); ++l) {
    if (l > 0) {
      h /= 2;
      w /= 2;
    }
    for (int cout : config.blocks[l]) {
      flops += nn::conv3x3_flops(cin, cout, h, w);
      cin = cout;
    }
  }
  return flops;
}

void Lpips::plan(int h, int w) {
  if (h <= 0 || w <= 0) throw std::invalid_argument(fmt::format("Lpips: image size {}x{} must be positive", w, h));
  h_ = h;
  w_ = w;
  live_blocks_ = 0;
  for (size_t l = 0; l < blocks_.size(); ++l) {
    if (l > 0) {
      h /= 2;
      w /= 2;
    }
    blocks_[l].h = h;
    blocks_[l].w = w;
    if (h > 0 && w > 0) live_blocks_ = static_cast<int>(l) + 1;
  }
}

void Lpips::trunk(ocl::Queue& q, const ocl::DeviceBuffer<float>& scaled, bool for_target) {
  const ocl::DeviceBuffer<float>* cur = &scaled;
  int cin = 3;
  size_t k = 0;
  for (int l = 0; l < live_blocks_; ++l) {
    Block& b = blocks_[l];
    if (l > 0) {
      const Block& prev = blocks_[l - 1];
      ocl::DeviceBuffer<float>& dst = for_target ? scratch_a_ : b.pooled;
      layers_.maxpool_forward(q, for_target ? prev.target_tap : prev.outs.back(), cin, prev.h, prev.w, dst);
      cur = &dst;
    }
    for (size_t j = 0; j < b.outs.size(); ++j, ++k) {
      ocl::DeviceBuffer<float>* dst = &b.outs[j];
      if (for_target) dst = j + 1 == b.outs.size() ? &b.target_tap : (cur == &scratch_a_ ? &scratch_b_ : &scratch_a_);
      layers_.conv3x3_forward(q, convs_[k], *cur, b.h, b.w, true, *dst);
      cur = dst;
    }
    cin = b.c;
  }
}

void Lpips::set_target(ocl::Queue& q, const ocl::DeviceBuffer<float>& target, int h, int w) {
  plan(h, w);
  if (target.size() != static_cast<size_t>(3) * h * w)
    throw std::invalid_argument(
        fmt::format("Lpips target has {} floats, expected 3*h*w = {}", target.size(), static_cast<size_t>(3) * h * w));
  layers_.channel_affine(q, fwd_scale_, fwd_shift_, target, 3, h * w, false, scaled_);
  trunk(q, scaled_, true);
  target_set_ = true;
  forward_done_ = false;
}

double Lpips::forward(ocl::Queue& q, const ocl::DeviceBuffer<float>& pred) {
  if (!target_set_) throw std::logic_error("Lpips::forward: set_target() first");
  if (pred.size() != static_cast<size_t>(3) * h_ * w_)
    throw std::invalid_argument(
        fmt::format("Lpips pred has {} floats, expected 3*h*w = {} (the target's size)", pred.size(), 3 * h_ * w_));
  layers_.channel_affine(q, fwd_scale_, fwd_shift_, pred, 3, h_ * w_, false, scaled_);
  trunk(q, scaled_, false);
  for (int l = 0; l < live_blocks_; ++l) {
    Block& b = blocks_[l];
    const int n = b.h * b.w;
    const size_t global = ocl::round_up((static_cast<size_t>(n) + 15) / 16, kWg);
    b.partial.resize(ctx_, global / kWg);
    layer_fwd_.args(b.c, n, b.outs.back().get(), b.target_tap.get(), b.lin.get(), b.partial.get());
    q.launch(layer_fwd_, cl::NDRange(global), cl::NDRange(kWg));
  }
  layer_losses_.assign(blocks_.size(), 0.0);
  double total = 0.0;
  for (int l = 0; l < live_blocks_; ++l) {
    double s = 0.0;
    for (float v : blocks_[l].partial.read(q)) s += v;
    layer_losses_[l] = s / (static_cast<double>(blocks_[l].h) * blocks_[l].w);
    total += layer_losses_[l];
  }
  forward_done_ = true;
  return total;
}

void Lpips::backward(ocl::Queue& q, float v_loss, ocl::DeviceBuffer<float>& v_pred, bool accumulate) {
  if (!forward_done_) throw std::logic_error("Lpips::backward: forward() first");
  ocl::DeviceBuffer<float>* g = &grad_a_;
  ocl::DeviceBuffer<float>* other = &grad_b_;
  int k = config_.conv_count();
  for (int l = blocks_.size() - 1; l >= live_blocks_; --l) k -= static_cast<int>(blocks_[l].outs.size());
  for (int l = live_blocks_ - 1; l >= 0; --l) {
    Block& b = blocks_[l];
    const int n = b.h * b.w;
    const bool join = l + 1 < live_blocks_;  // g already holds the gradient from the deeper blocks
    if (!join) g->resize(ctx_, static_cast<size_t>(b.c) * n);
    layer_bwd_.args(b.c, n, static_cast<float>(v_loss / n), join ? 1 : 0, b.outs.back().get(), b.target_tap.get(),
                    b.lin.get(), g->get());
    q.launch(layer_bwd_, cl::NDRange(ocl::round_up((static_cast<size_t>(n) + 15) / 16, kWg)), cl::NDRange(kWg));
    for (size_t j = b.outs.size(); j-- > 0;) {
      --k;
      layers_.relu_backward(q, b.outs[j], *g);
      layers_.conv3x3_backward_input(q, convs_[k], *g, b.h, b.w, *other);
      std::swap(g, other);
    }
    if (l > 0) {
      const Block& prev = blocks_[l - 1];
      layers_.maxpool_backward(q, prev.outs.back(), *g, prev.c, prev.h, prev.w, *other);
      std::swap(g, other);
    }
  }
  if (accumulate && v_pred.size() != static_cast<size_t>(3) * h_ * w_)
    throw std::invalid_argument(fmt::format("Lpips v_pred has {} floats, expected {}", v_pred.size(), 3 * h_ * w_));
  // Scaling layer backward: d/dx of (2x - 1 - shift) / scale is 2 / scale.
  layers_.channel_affine(q, bwd_scale_, zero3_, *g, 3, h_ * w_, accumulate, v_pred);
}

}  // namespace handsplat::ops
