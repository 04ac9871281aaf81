// 2x2 max-pool, stride 2, floor semantics (a trailing odd row or column is dropped), planar
// [C, H, W], and its backward, which routes each output gradient to the first maximum of its
// window in row-major order, as the reference does. Partners: ops/nn/layers.hpp, ref/nn/vgg.hpp.
#include "common/defs.clh"

// One work-item per output pixel; global (wo rounded, ho, c).
__kernel void maxpool2x2_forward(int h, int w,
                                 __global const float* in,  // [c, h, w]
                                 __global float* out) {     // [c, h/2, w/2]
  const int x = (int)get_global_id(0), y = (int)get_global_id(1), c = (int)get_global_id(2);
  const int ho = h / 2, wo = w / 2;
  if (x >= wo || y >= ho) return;
  __global const float* r0 = in + ((size_t)c * h + 2 * y) * w + 2 * x;
  __global const float* r1 = r0 + w;
  out[((size_t)c * ho + y) * wo + x] = fmax(fmax(r0[0], r0[1]), fmax(r1[0], r1[1]));
}

// One work-item per output pixel writes its whole 2x2 window (windows do not overlap); the
// dropped odd row/column is zeroed by the work-items of the last window row/column.
__kernel void maxpool2x2_backward(int h, int w,
                                  __global const float* in,     // [c, h, w] forward input
                                  __global const float* v_out,  // [c, h/2, w/2]
                                  __global float* v_in) {       // [c, h, w]
  const int x = (int)get_global_id(0), y = (int)get_global_id(1), c = (int)get_global_id(2);
  const int ho = h / 2, wo = w / 2;
  if (x >= wo || y >= ho) return;
  const size_t base = ((size_t)c * h + 2 * y) * w + 2 * x;
  const size_t idx[4] = {base, base + 1, base + w, base + w + 1};
  int best = 0;
  for (int i = 1; i < 4; ++i)
    if (in[idx[i]] > in[idx[best]]) best = i;
  const float g = v_out[((size_t)c * ho + y) * wo + x];
  for (int i = 0; i < 4; ++i) v_in[idx[i]] = i == best ? g : 0.f;
  const bool last_x = x == wo - 1 && (w & 1), last_y = y == ho - 1 && (h & 1);
  if (last_x) {
    v_in[base + 2] = 0.f;
    v_in[base + w + 2] = 0.f;
  }
  if (last_y) {
    v_in[base + 2 * w] = 0.f;
    v_in[base + 2 * w + 1] = 0.f;
    if (last_x) v_in[base + 2 * w + 2] = 0.f;
  }
}
