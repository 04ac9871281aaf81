// 3x3 convolution, stride 1, zero padding 1, planar [C, H, W], with optional fused bias + ReLU.
// The input gradient of a convolution is the same operation with transposed, flipped weights, so
// these kernels (conv3x3 by rows, conv3x3_flat for narrow images) serve forward and backward;
// host/ops/nn/layers.cpp prepares both weight sets. Partners: ops/nn/layers.hpp, ref/nn/vgg.hpp.
#include "common/defs.clh"
#include "common/row16.clh"

// Output channels per work-item (register tile); each holds 16 output pixels of one row in a float16.
#ifndef CONV_CO
#define CONV_CO 16
#endif

#if CONV_CO == 8
typedef float8 wvec;
#define WLOAD(p) vload8(0, p)
#elif CONV_CO == 16
typedef float16 wvec;
#define WLOAD(p) vload16(0, p)
#elif CONV_CO == 4
typedef float4 wvec;
#define WLOAD(p) vload4(0, p)
#else
#error CONV_CO must be 4, 8 or 16
#endif

// Work-item (chunk, y, group): pixels x0 = 16*chunk .. x0+15 of row y, output channels
// co0 = CONV_CO*group .. co0+CONV_CO-1. Global size (ceil(w/16) rounded to the local size, h, cout_pad/CONV_CO).
__kernel void conv3x3(int cin, int cout, int h, int w,
                      __global const float* in,      // [cin, h, w]
                      __global const float* weight,  // [cout_pad / CONV_CO, cin, 9, CONV_CO] (zero-padded)
                      __global const float* bias,    // [cout_pad]
                      int relu,                      // 1: out = max(conv + bias, 0)
                      __global float* out) {         // [cout, h, w]
  const int x0 = (int)get_global_id(0) * 16;
  const int y = (int)get_global_id(1);
  const int group = (int)get_global_id(2);
  if (x0 >= w || y >= h) return;
  const int co0 = group * CONV_CO;
  const size_t plane = (size_t)h * w;

  float16 acc[CONV_CO];
  const wvec b = WLOAD(bias + co0);
#pragma unroll
  for (int j = 0; j < CONV_CO; ++j) acc[j] = (float16)(((const float*)&b)[j]);

  __global const float* wg = weight + (size_t)group * cin * 9 * CONV_CO;
  for (int ci = 0; ci < cin; ++ci) {
    __global const float* plane_in = in + (size_t)ci * plane;
    __global const float* wc = wg + (size_t)ci * 9 * CONV_CO;
    for (int ky = 0; ky < 3; ++ky) {
      const int iy = y + ky - 1;
      if (iy < 0 || iy >= h) continue;
      __global const float* row = plane_in + (size_t)iy * w;
      const float16 m = load16_padded(row, x0, w);
      const float l = x0 > 0 ? row[x0 - 1] : 0.f;
      const float r = x0 + 16 < w ? row[x0 + 16] : 0.f;
      // The taps kx = 0, 1, 2 read pixels x-1, x, x+1: the chunk shifted by one lane either way.
      const float16 left = (float16)(l, m.s0123, m.s4567, m.s89ab, m.scde);
      const float16 right = (float16)(m.s1234, m.s5678, m.s9abc, m.sdef, r);
      const wvec w0 = WLOAD(wc + (ky * 3 + 0) * CONV_CO);
      const wvec w1 = WLOAD(wc + (ky * 3 + 1) * CONV_CO);
      const wvec w2 = WLOAD(wc + (ky * 3 + 2) * CONV_CO);
#pragma unroll
      for (int j = 0; j < CONV_CO; ++j) {
        acc[j] = fma(left, (float16)(((const float*)&w0)[j]), acc[j]);
        acc[j] = fma(m, (float16)(((const float*)&w1)[j]), acc[j]);
        acc[j] = fma(right, (float16)(((const float*)&w2)[j]), acc[j]);
      }
    }
  }

#pragma unroll
  for (int j = 0; j < CONV_CO; ++j) {
    if (co0 + j >= cout) break;
    const float16 v = relu ? fmax(acc[j], (float16)(0.f)) : acc[j];
    __global float* o = out + (size_t)(co0 + j) * plane + (size_t)y * w;
    store16_clipped(v, o, x0, w);
  }
}

// Narrow images (w < 16, the deep VGG blocks of a training patch): the 16 lanes run over the
// flattened plane instead of one row, so no lanes idle past the row end. Lane p reads flat index
// p + (ky-1) w + (kx-1), which is pixel (y+ky-1, x+kx-1) whenever that pixel exists; the masks
// zero the taps that fall outside the image. Global (ceil(h*w/16) rounded, 1, cout_pad/CONV_CO).
__kernel void conv3x3_flat(int cin, int cout, int h, int w,
                           __global const float* in,      // [cin, h, w]
                           __global const float* weight,  // [cout_pad / CONV_CO, cin, 9, CONV_CO]
                           __global const float* bias,    // [cout_pad]
                           int relu,
                           __global float* out) {  // [cout, h, w]
  const int plane = h * w;
  const int p0 = (int)get_global_id(0) * 16;
  const int group = (int)get_global_id(2);
  if (p0 >= plane) return;
  const int co0 = group * CONV_CO;
  const int16 p = (int16)(p0) + (int16)(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
  const int16 y = p / w, x = p - (p / w) * w;
  const int16 valid = p < plane;
  const int16 has_left = x > 0, has_right = x < w - 1;

  float16 acc[CONV_CO];
  const wvec b = WLOAD(bias + co0);
#pragma unroll
  for (int j = 0; j < CONV_CO; ++j) acc[j] = (float16)(((const float*)&b)[j]);

  __global const float* wg = weight + (size_t)group * cin * 9 * CONV_CO;
  for (int ci = 0; ci < cin; ++ci) {
    __global const float* src = in + (size_t)ci * plane;
    __global const float* wc = wg + (size_t)ci * 9 * CONV_CO;
    for (int ky = 0; ky < 3; ++ky) {
      const int16 row_ok = valid & (y + (ky - 1) >= 0) & (y + (ky - 1) < h);
      const int o = p0 + (ky - 1) * w;
      float16 left, mid, right;
      if (o - 1 >= 0 && o + 17 <= plane) {
        left = vload16(0, src + o - 1);
        mid = vload16(0, src + o);
        right = vload16(0, src + o + 1);
      } else {
        float t[18];
        for (int i = 0; i < 18; ++i) t[i] = (o - 1 + i >= 0 && o - 1 + i < plane) ? src[o - 1 + i] : 0.f;
        left = vload16(0, t);
        mid = vload16(0, t + 1);
        right = vload16(0, t + 2);
      }
      left = select((float16)(0.f), left, row_ok & has_left);
      mid = select((float16)(0.f), mid, row_ok);
      right = select((float16)(0.f), right, row_ok & has_right);
      const wvec w0 = WLOAD(wc + (ky * 3 + 0) * CONV_CO);
      const wvec w1 = WLOAD(wc + (ky * 3 + 1) * CONV_CO);
      const wvec w2 = WLOAD(wc + (ky * 3 + 2) * CONV_CO);
#pragma unroll
      for (int j = 0; j < CONV_CO; ++j) {
        acc[j] = fma(left, (float16)(((const float*)&w0)[j]), acc[j]);
        acc[j] = fma(mid, (float16)(((const float*)&w1)[j]), acc[j]);
        acc[j] = fma(right, (float16)(((const float*)&w2)[j]), acc[j]);
      }
    }
  }

#pragma unroll
  for (int j = 0; j < CONV_CO; ++j) {
    if (co0 + j >= cout) break;
    const float16 v = relu ? fmax(acc[j], (float16)(0.f)) : acc[j];
    __global float* o = out + (size_t)(co0 + j) * plane;
    store16_clipped(v, o, p0, plane);
  }
}
