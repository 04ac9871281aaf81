// Device layers of the (frozen) VGG trunk: 3x3 convolution forward with fused bias + ReLU, its
// input gradient, ReLU backward, 2x2 max-pool forward/backward, per-channel affine map.
// Partners: kernels/nn/{conv2d,pointwise,maxpool}.cl, ref/nn/vgg.hpp (double reference),
// tests/ops/test_nn_layers.cpp, bench/bench_nn.cpp. All tensors planar [C, H, W].
#pragma once

#include "handsplat/cl/buffer.hpp"
#include "handsplat/vgg/network.hpp"

namespace handsplat::ops::nn {

// One convolution's frozen weights on the device, packed for the conv3x3 kernel in both directions.
struct DeviceConv {
  int cin = 0, cout = 0;
  ocl::DeviceBuffer<float> weight, bias;    // forward: [cout_pad/CO, cin, 9, CO], [cout_pad]
  ocl::DeviceBuffer<float> weight_t, zero;  // input gradient: transposed + flipped, [cin_pad/CO, cout, 9, CO]; zeros
};

struct NnOptions {
  int conv_co = 16;    // output channels per work-item: 4, 8 or 16 (16 measured fastest, docs/lpips.md)
  int conv_local = 1;  // work-items per group along the row chunks
};

// Not thread-safe (kernel objects carry arguments): one per host thread.
class NnLayers {
 public:
  explicit NnLayers(ocl::Context& ctx, const NnOptions& options = {});

  DeviceConv upload_conv(ocl::Queue& q, const vgg::ConvParams& p) const;

  // out [cout, h, w] = conv(in [cin, h, w]) + bias, then max(., 0) when relu. out is resized.
  void conv3x3_forward(ocl::Queue& q, const DeviceConv& conv, const ocl::DeviceBuffer<float>& in, int h, int w,
                       bool relu, ocl::DeviceBuffer<float>& out);
  // v_in [cin, h, w] = dL/d(in) given v_out [cout, h, w] = dL/d(pre-activation). v_in is resized.
  void conv3x3_backward_input(ocl::Queue& q, const DeviceConv& conv, const ocl::DeviceBuffer<float>& v_out, int h,
                              int w, ocl::DeviceBuffer<float>& v_in);
  // v [n] *= (out [n] > 0).
  void relu_backward(ocl::Queue& q, const ocl::DeviceBuffer<float>& out, ocl::DeviceBuffer<float>& v);
  // out [c, h/2, w/2]; resized.
  void maxpool_forward(ocl::Queue& q, const ocl::DeviceBuffer<float>& in, int c, int h, int w,
                       ocl::DeviceBuffer<float>& out);
  // v_in [c, h, w] from the forward input in [c, h, w] and v_out [c, h/2, w/2]; resized.
  void maxpool_backward(ocl::Queue& q, const ocl::DeviceBuffer<float>& in, const ocl::DeviceBuffer<float>& v_out, int c,
                        int h, int w, ocl::DeviceBuffer<float>& v_in);
  // out [c, plane] (+)= in * scale[c] + shift[c]; out is resized unless accumulating.
  void channel_affine(ocl::Queue& q, const ocl::DeviceBuffer<float>& scale, const ocl::DeviceBuffer<float>& shift,
                      const ocl::DeviceBuffer<float>& in, int c, int plane, bool accumulate,
                      ocl::DeviceBuffer<float>& out);

  const NnOptions& options() const { return options_; }
  ocl::Context& context() const { return ctx_; }

 private:
  void conv(ocl::Queue& q, int cin, int cout, const ocl::DeviceBuffer<float>& weight,
            const ocl::DeviceBuffer<float>& bias, const ocl::DeviceBuffer<float>& in, int h, int w, bool relu,
            ocl::DeviceBuffer<float>& out);

  ocl::Context& ctx_;
  NnOptions options_;
  ocl::Kernel conv_, conv_flat_, affine_, relu_bwd_, pool_fwd_, pool_bwd_;
};

// FLOPs of one 3x3 convolution (2 per multiply-add), the figure bench_nn reports against.
inline double conv3x3_flops(int cin, int cout, int h, int w) { return 2.0 * 9.0 * cin * cout * h * w; }

}  // namespace handsplat::ops::nn
