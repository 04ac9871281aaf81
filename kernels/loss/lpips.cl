// One LPIPS layer distance and its gradient: u = f / (sqrt(sum_c f_c^2) + 1e-10) per pixel, loss
// = mean over pixels of sum_c lin_c (u0_c - u1_c)^2, f0 the prediction's features, f1 the target's.
// Partners: ops/loss/lpips.hpp (host), ref/nn/vgg.hpp (lpips_layer_forward/backward).
#include "common/defs.clh"
#include "common/lane_sum.clh"
#include "common/row16.clh"

#define LPIPS_EPS 1e-10f

// Work-item: pixels 16*gid .. +15. Writes one partial sum (not yet divided by n) per work-group.
__kernel void lpips_layer_forward(int c, int n,               // channels, pixels (h * w)
                                  __global const float* f0,   // [c, n]
                                  __global const float* f1,   // [c, n]
                                  __global const float* lin,  // [c]
                                  __global float* partial) {  // [groups]
  __local float scratch[HANDSPLAT_WG];
  const int i0 = (int)get_global_id(0) * 16;
  float sum = 0.f;
  if (i0 < n) {
    float16 s0 = 0.f, s1 = 0.f;
    for (int k = 0; k < c; ++k) {
      const float16 a = load16_padded(f0 + (size_t)k * n, i0, n), b = load16_padded(f1 + (size_t)k * n, i0, n);
      s0 = fma(a, a, s0);
      s1 = fma(b, b, s1);
    }
    const float16 r0 = 1.f / (sqrt(s0) + LPIPS_EPS), r1 = 1.f / (sqrt(s1) + LPIPS_EPS);
    float16 acc = 0.f;
    for (int k = 0; k < c; ++k) {
      const float16 d = load16_padded(f0 + (size_t)k * n, i0, n) * r0 - load16_padded(f1 + (size_t)k * n, i0, n) * r1;
      acc = fma((float16)(lin[k]) * d, d, acc);
    }
    sum = lane_sum16(acc);  // lanes past n hold d = 0
  }
  const int lid = (int)get_local_id(0);
  scratch[lid] = sum;
  barrier(CLK_LOCAL_MEM_FENCE);
  for (int s = HANDSPLAT_WG / 2; s > 0; s >>= 1) {
    if (lid < s) scratch[lid] += scratch[lid + s];
    barrier(CLK_LOCAL_MEM_FENCE);
  }
  if (lid == 0) partial[get_group_id(0)] = scratch[0];
}

// v_f0 (+)= v_scale * dL/df0 where v_scale = dL_total/dL_layer / n. With a = dL/du0 =
// 2 v_scale lin (u0 - u1): dL/df0 = a / n0 - f0 (a . f0) / (n0^2 |f0|), the second term taken
// as 0 at f0 = 0 where it vanishes (it is bounded by |a| |f0| / n0^2).
__kernel void lpips_layer_backward(int c, int n, float v_scale,
                                   int accumulate,             // 1: add into v_f0
                                   __global const float* f0,   // [c, n]
                                   __global const float* f1,   // [c, n]
                                   __global const float* lin,  // [c]
                                   __global float* v_f0) {     // [c, n]
  const int i0 = (int)get_global_id(0) * 16;
  if (i0 >= n) return;
  float16 s0 = 0.f, s1 = 0.f;
  for (int k = 0; k < c; ++k) {
    const float16 a = load16_padded(f0 + (size_t)k * n, i0, n), b = load16_padded(f1 + (size_t)k * n, i0, n);
    s0 = fma(a, a, s0);
    s1 = fma(b, b, s1);
  }
  const float16 len0 = sqrt(s0);
  const float16 r0 = 1.f / (len0 + LPIPS_EPS), r1 = 1.f / (sqrt(s1) + LPIPS_EPS);
  float16 af = 0.f;
  for (int k = 0; k < c; ++k) {
    const float16 a = load16_padded(f0 + (size_t)k * n, i0, n), b = load16_padded(f1 + (size_t)k * n, i0, n);
    af = fma((2.f * v_scale * lin[k]) * (a * r0 - b * r1), a, af);
  }
  const float16 t = select((float16)(0.f), af * r0 * r0 / len0, len0 > (float16)(0.f));
  for (int k = 0; k < c; ++k) {
    const float16 a = load16_padded(f0 + (size_t)k * n, i0, n), b = load16_padded(f1 + (size_t)k * n, i0, n);
    __global float* dst = v_f0 + (size_t)k * n;
    float16 g = (2.f * v_scale * lin[k]) * (a * r0 - b * r1) * r0 - a * t;
    if (accumulate) g += load16_padded(dst, i0, n);
    store16_clipped(g, dst, i0, n);
  }
}
