// Elementwise layers of the LPIPS network: per-channel affine map (the LPIPS ScalingLayer forward,
// and its backward, optionally accumulating), ReLU backward through the ReLU's output.
// Partners: ops/nn/layers.hpp, ref/nn/vgg.hpp.
#include "common/defs.clh"

// One work-item per 16 consecutive values of one channel plane; global (ceil(plane/16) rounded, c).
__kernel void channel_affine(int plane,                    // h * w
                             __global const float* scale,  // [c]
                             __global const float* shift,  // [c]
                             int accumulate,               // 1: out += in * scale + shift
                             __global const float* in,     // [c, h, w]
                             __global float* out) {        // [c, h, w]
  const int i0 = (int)get_global_id(0) * 16;
  const int c = (int)get_global_id(1);
  if (i0 >= plane) return;
  const float a = scale[c], b = shift[c];
  __global const float* src = in + (size_t)c * plane;
  __global float* dst = out + (size_t)c * plane;
  if (i0 + 16 <= plane) {
    float16 v = fma(vload16(0, src + i0), (float16)(a), (float16)(b));
    if (accumulate) v += vload16(0, dst + i0);
    vstore16(v, 0, dst + i0);
  } else {
    for (int i = i0; i < plane; ++i) dst[i] = fma(src[i], a, b) + (accumulate ? dst[i] : 0.f);
  }
}

// v *= (out > 0), over n values; one work-item per 16.
__kernel void relu_backward(int n,
                            __global const float* out,  // [n] ReLU output
                            __global float* v) {        // [n] gradient, updated in place
  const int i0 = (int)get_global_id(0) * 16;
  if (i0 >= n) return;
  if (i0 + 16 <= n) {
    const float16 o = vload16(0, out + i0);
    vstore16(select((float16)(0.f), vload16(0, v + i0), o > (float16)(0.f)), 0, v + i0);
  } else {
    for (int i = i0; i < n; ++i) v[i] = out[i] > 0.f ? v[i] : 0.f;
  }
}
