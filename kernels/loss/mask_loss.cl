// The mask loss of seed paper eq. 5 per element, in float16 row lanes:
//   in-mask term  m(p) · |pred − gt|  (or (pred − gt)² with L2),   background term (1 − u(p)) · pred,
// u the union of every agent's mask; both terms are written per element for the deterministic sum
// (kernels/optim/reduce.cl) and their weighted derivative is added into the gradient image.
// Also mask_union (u = max over the agents' masks). Partners: host/ops/loss/mask_loss.cpp,
// host/ref/loss/losses.cpp (reference), tests/ops/test_loss_mask.cpp.
#include "common/defs.clh"

float16 load_lanes(__global const float* row, const int x0, const int width) {
  if (x0 + 16 <= width) return vload16(0, row + x0);
  float t[16];
  for (int i = 0; i < 16; ++i) t[i] = x0 + i < width ? row[x0 + i] : 0.0f;
  return vload16(0, t);
}

void store_lanes(const float16 v, __global float* row, const int x0, const int width) {
  if (x0 + 16 <= width) {
    vstore16(v, 0, row + x0);
    return;
  }
  float t[16];
  vstore16(v, 0, t);
  for (int i = 0; x0 + i < width; ++i) row[x0 + i] = t[i];
}

// global (ceil(W/16), H, C). w_in and w_bg are the terms' weights divided by C·H·W (the means).
__kernel void mask_loss(const int width, const int height, const int l2, const float w_in, const float w_bg,
                        __global const float* pred,   // [C, H, W]
                        __global const float* gt,     // [C, H, W]
                        __global const float* mask,   // [H, W] this agent's mask m
                        __global const float* umask,  // [H, W] union of all agents' masks u
                        __global float* terms,        // [2, C, H, W] out: in-mask, background (unweighted)
                        __global float* grad) {       // [C, H, W] accumulated
  const int x0 = get_global_id(0) * 16, y = get_global_id(1), c = get_global_id(2);
  if (x0 >= width) return;
  const size_t plane = (size_t)width * height, cp = get_global_size(2) * plane;
  const size_t row = (size_t)c * plane + (size_t)y * width, mrow = (size_t)y * width;
  const float16 p = load_lanes(pred + row, x0, width), d = p - load_lanes(gt + row, x0, width);
  const float16 m = load_lanes(mask + mrow, x0, width), bg = 1.0f - load_lanes(umask + mrow, x0, width);
  // sign(0) = 0: the L1 subgradient chosen at a tie.
  const float16 in_term = l2 ? m * d * d : m * fabs(d);
  const float16 v_in = l2 ? 2.0f * m * d : m * sign(d);
  store_lanes(in_term, terms + row, x0, width);
  store_lanes(bg * p, terms + cp + row, x0, width);
  store_lanes(load_lanes(grad + row, x0, width) + w_in * v_in + w_bg * bg, grad + row, x0, width);
}

// out[p] = max_k masks[k, p], sixteen pixels per work-item.
__kernel void mask_union(const uint pixels, const uint agents,
                         __global const float* masks,  // [K, H, W]
                         __global float* out) {        // [H, W]
  const uint i0 = get_global_id(0) * 16u;
  if (i0 >= pixels) return;
  if (i0 + 16u <= pixels) {
    float16 u = (float16)(0.0f);
    for (uint k = 0; k < agents; ++k) u = fmax(u, vload16(0, masks + (size_t)k * pixels + i0));
    vstore16(u, 0, out + i0);
  } else {
    for (uint i = i0; i < pixels; ++i) {
      float u = 0.0f;
      for (uint k = 0; k < agents; ++k) u = fmax(u, masks[(size_t)k * pixels + i]);
      out[i] = u;
    }
  }
}
