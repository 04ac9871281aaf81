// Host wrappers of the VGG layer kernels (ops/nn/layers.hpp): weight packing for the vectorised
// 3x3 convolution, size checks, launch geometry. Kernels: kernels/nn/*.cl; reference: ref/nn/vgg.hpp.
#include "handsplat/ops/nn/layers.hpp"

#include <fmt/format.h>

#include <stdexcept>
#include <string>

namespace handsplat::ops::nn {

namespace {

void require(const char* what, size_t got, size_t want) {
  if (got != want) throw std::invalid_argument(fmt::format("{} has {} floats, expected {}", what, got, want));
}

void require_dims(const char* op, int c, int h, int w) {
  if (c <= 0 || h < 0 || w < 0) throw std::invalid_argument(fmt::format("{}: bad shape [{}, {}, {}]", op, c, h, w));
}

// Packs weight [cout, cin, 3, 3] into [cout_pad/co, cin, 9, co] with zero padding, so a work-item
// loads the co weights of one (input channel, tap) as one vector. flip_transpose packs instead the
// weights of the input-gradient convolution: w'[ci, co, ky, kx] = w[co, ci, 2-ky, 2-kx].
std::vector<float> pack(const vgg::ConvParams& p, int co_tile, bool flip_transpose) {
  const int out_c = flip_transpose ? p.cin : p.cout, in_c = flip_transpose ? p.cout : p.cin;
  const int out_pad = static_cast<int>(ocl::round_up(out_c, co_tile));
  std::vector<float> packed(static_cast<size_t>(out_pad) * in_c * 9, 0.f);
  for (int o = 0; o < out_c; ++o)
    for (int i = 0; i < in_c; ++i)
      for (int t = 0; t < 9; ++t) {
        const float v = flip_transpose ? p.weight[(static_cast<size_t>(i) * p.cin + o) * 9 + (8 - t)]
                                       : p.weight[(static_cast<size_t>(o) * p.cin + i) * 9 + t];
        packed[((static_cast<size_t>(o / co_tile) * in_c + i) * 9 + t) * co_tile + o % co_tile] = v;
      }
  return packed;
}

}  // namespace

NnLayers::NnLayers(ocl::Context& ctx, const NnOptions& options) : ctx_(ctx), options_(options) {
  if (options.conv_co != 4 && options.conv_co != 8 && options.conv_co != 16)
    throw std::invalid_argument(fmt::format("NnOptions::conv_co is {}, expected 4, 8 or 16", options.conv_co));
  if (options.conv_local < 1 || options.conv_local > 64)
    throw std::invalid_argument(fmt::format("NnOptions::conv_local is {}, expected 1..64", options.conv_local));
  const cl::Program cp = ctx.program("nn/conv2d.cl", fmt::format("-DCONV_CO={}", options.conv_co));
  conv_ = ocl::Kernel(cp, "conv3x3");
  conv_flat_ = ocl::Kernel(cp, "conv3x3_flat");
  const cl::Program pw = ctx.program("nn/pointwise.cl"), mp = ctx.program("nn/maxpool.cl");
  affine_ = ocl::Kernel(pw, "channel_affine");
  relu_bwd_ = ocl::Kernel(pw, "relu_backward");
  pool_fwd_ = ocl::Kernel(mp, "maxpool2x2_forward");
  pool_bwd_ = ocl::Kernel(mp, "maxpool2x2_backward");
}

DeviceConv NnLayers::upload_conv(ocl::Queue& q, const vgg::ConvParams& p) const {
  require("conv weight", p.weight.size(), static_cast<size_t>(p.cout) * p.cin * 9);
  require("conv bias", p.bias.size(), static_cast<size_t>(p.cout));
  const int co = options_.conv_co;
  DeviceConv d;
  d.cin = p.cin;
  d.cout = p.cout;
  const auto w = pack(p, co, false), wt = pack(p, co, true);
  std::vector<float> bias(ocl::round_up(p.cout, co), 0.f), zero(ocl::round_up(p.cin, co), 0.f);
  std::copy(p.bias.begin(), p.bias.end(), bias.begin());
  d.weight = ocl::DeviceBuffer<float>(ctx_, q, std::span<const float>(w), CL_MEM_READ_ONLY);
  d.weight_t = ocl::DeviceBuffer<float>(ctx_, q, std::span<const float>(wt), CL_MEM_READ_ONLY);
  d.bias = ocl::DeviceBuffer<float>(ctx_, q, std::span<const float>(bias), CL_MEM_READ_ONLY);
  d.zero = ocl::DeviceBuffer<float>(ctx_, q, std::span<const float>(zero), CL_MEM_READ_ONLY);
  return d;
}

void NnLayers::conv(ocl::Queue& q, int cin, int cout, const ocl::DeviceBuffer<float>& weight,
                    const ocl::DeviceBuffer<float>& bias, const ocl::DeviceBuffer<float>& in, int h, int w, bool relu,
                    ocl::DeviceBuffer<float>& out) {
  require_dims("conv3x3", cin, h, w);
  require("conv3x3 input", in.size(), static_cast<size_t>(cin) * h * w);
  out.resize(ctx_, static_cast<size_t>(cout) * h * w);
  if (h == 0 || w == 0) return;
  const size_t loc = static_cast<size_t>(options_.conv_local),
               groups = ocl::round_up(cout, options_.conv_co) / options_.conv_co;
  if (w < 16) {  // row chunks would leave lanes idle: run the lanes over the flattened plane
    conv_flat_.args(cin, cout, h, w, in.get(), weight.get(), bias.get(), relu ? 1 : 0, out.get());
    const size_t chunks = (static_cast<size_t>(h) * w + 15) / 16;
    q.launch(conv_flat_, cl::NDRange(ocl::round_up(chunks, loc), 1, groups), cl::NDRange(loc, 1, 1));
    return;
  }
  conv_.args(cin, cout, h, w, in.get(), weight.get(), bias.get(), relu ? 1 : 0, out.get());
  const size_t chunks = (static_cast<size_t>(w) + 15) / 16;
  q.launch(conv_, cl::NDRange(ocl::round_up(chunks, loc), h, groups), cl::NDRange(loc, 1, 1));
}

void NnLayers::conv3x3_forward(ocl::Queue& q, const DeviceConv& c, const ocl::DeviceBuffer<float>& in, int h, int w,
                               bool relu, ocl::DeviceBuffer<float>& out) {
  conv(q, c.cin, c.cout, c.weight, c.bias, in, h, w, relu, out);
}

void NnLayers::conv3x3_backward_input(ocl::Queue& q, const DeviceConv& c, const ocl::DeviceBuffer<float>& v_out, int h,
                                      int w, ocl::DeviceBuffer<float>& v_in) {
  conv(q, c.cout, c.cin, c.weight_t, c.zero, v_out, h, w, false, v_in);
}

void NnLayers::relu_backward(ocl::Queue& q, const ocl::DeviceBuffer<float>& out, ocl::DeviceBuffer<float>& v) {
  require("relu_backward gradient", v.size(), out.size());
  if (v.empty()) return;
  relu_bwd_.args(static_cast<cl_int>(v.size()), out.get(), v.get());
  q.launch(relu_bwd_, cl::NDRange(ocl::round_up((v.size() + 15) / 16, 64)), cl::NDRange(64));
}

void NnLayers::maxpool_forward(ocl::Queue& q, const ocl::DeviceBuffer<float>& in, int c, int h, int w,
                               ocl::DeviceBuffer<float>& out) {
  require_dims("maxpool", c, h, w);
  require("maxpool input", in.size(), static_cast<size_t>(c) * h * w);
  const int ho = h / 2, wo = w / 2;
  out.resize(ctx_, static_cast<size_t>(c) * ho * wo);
  if (ho == 0 || wo == 0) return;
  pool_fwd_.args(h, w, in.get(), out.get());
  q.launch(pool_fwd_, cl::NDRange(ocl::round_up(wo, 16), ho, c), cl::NDRange(16, 1, 1));
}

void NnLayers::maxpool_backward(ocl::Queue& q, const ocl::DeviceBuffer<float>& in,
                                const ocl::DeviceBuffer<float>& v_out, int c, int h, int w,
                                ocl::DeviceBuffer<float>& v_in) {
  require_dims("maxpool_backward", c, h, w);
  const int ho = h / 2, wo = w / 2;
  require("maxpool_backward input", in.size(), static_cast<size_t>(c) * h * w);
  require("maxpool_backward output gradient", v_out.size(), static_cast<size_t>(c) * ho * wo);
  v_in.resize(ctx_, static_cast<size_t>(c) * h * w);
  if (ho == 0 || wo == 0) {  // no window: every input gradient is zero
    v_in.fill(q, 0.f);
    return;
  }
  pool_bwd_.args(h, w, in.get(), v_out.get(), v_in.get());
  q.launch(pool_bwd_, cl::NDRange(ocl::round_up(wo, 16), ho, c), cl::NDRange(16, 1, 1));
}

void NnLayers::channel_affine(ocl::Queue& q, const ocl::DeviceBuffer<float>& scale,
                              const ocl::DeviceBuffer<float>& shift, const ocl::DeviceBuffer<float>& in, int c,
                              int plane, bool accumulate, ocl::DeviceBuffer<float>& out) {
  require_dims("channel_affine", c, plane, 1);
  require("channel_affine scale", scale.size(), static_cast<size_t>(c));
  require("channel_affine shift", shift.size(), static_cast<size_t>(c));
  require("channel_affine input", in.size(), static_cast<size_t>(c) * plane);
  if (accumulate)
    require("channel_affine output", out.size(), static_cast<size_t>(c) * plane);
  else
    out.resize(ctx_, static_cast<size_t>(c) * plane);
  if (plane == 0) return;
  affine_.args(plane, scale.get(), shift.get(), accumulate ? 1 : 0, in.get(), out.get());
  q.launch(affine_, cl::NDRange(ocl::round_up((static_cast<size_t>(plane) + 15) / 16, 64), c), cl::NDRange(64, 1));
}

}  // namespace handsplat::ops::nn
