// The mask loss of seed paper eq. 5 per element, in float16 row lanes:
//   in-mask term  m(p) · |pred − gt|  (or (pred − gt)² with L2),   background term (1 − u(p)) · |pred − b_c|,
// u the union of every agent's mask, b the colour the render was composited over (black in the
// paper's wording, a random colour per iteration in the released code's practice); both terms are
// written per element for the deterministic sum (kernels/optim/reduce.cl) and their weighted
// derivative is added into the gradient image. Also mask_union (u = max over the agents' masks) and
// mask_composite (m·x + (1 − m)·b, what the released code feeds SSIM) with its vjp. Partners:
// host/ops/loss/mask_loss.cpp, host/ref/loss/losses.cpp (reference), tests/ops/test_loss_mask.cpp.
#include "common/defs.clh"
#include "common/row16.clh"

float channel_of(const int c, const float b0, const float b1, const float b2) {
  return c == 0 ? b0 : (c == 1 ? b1 : b2);
}

// global (ceil(W/16), H, C). w_in and w_bg are the terms' weights times their normalisers (1/(C·H·W)
// for means over the image, 1/area for the released code's); b0..b2 the background colour (channel
// c >= 2 takes b2).
__kernel void mask_loss(const int width, const int height, const int l2, const float w_in, const float w_bg,
                        const float b0, const float b1, const float b2,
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
  const float16 p = load16_padded(pred + row, x0, width), d = p - load16_padded(gt + row, x0, width);
  const float16 m = load16_padded(mask + mrow, x0, width), bg = 1.0f - load16_padded(umask + mrow, x0, width);
  const float16 e = p - channel_of(c, b0, b1, b2);
  // sign(0) = 0: the L1 subgradient chosen at a tie (also where nothing covers a pixel over b).
  const float16 in_term = l2 ? m * d * d : m * fabs(d);
  const float16 v_in = l2 ? 2.0f * m * d : m * sign(d);
  store16_clipped(in_term, terms + row, x0, width);
  store16_clipped(bg * fabs(e), terms + cp + row, x0, width);
  store16_clipped(load16_padded(grad + row, x0, width) + w_in * v_in + w_bg * bg * sign(e), grad + row, x0, width);
}

// out = m·x + (1 − m)·b_c: the image as the released code compares it, the agent inside its mask and
// the background colour elsewhere. global (ceil(W/16), H, C).
__kernel void mask_composite(const int width, const int height, const float b0, const float b1, const float b2,
                             __global const float* x,     // [C, H, W]
                             __global const float* mask,  // [H, W]
                             __global float* out) {       // [C, H, W]
  const int x0 = get_global_id(0) * 16, y = get_global_id(1), c = get_global_id(2);
  if (x0 >= width) return;
  const size_t plane = (size_t)width * height;
  const size_t row = (size_t)c * plane + (size_t)y * width, mrow = (size_t)y * width;
  const float16 m = load16_padded(mask + mrow, x0, width);
  store16_clipped(m * load16_padded(x + row, x0, width) + (1.0f - m) * channel_of(c, b0, b1, b2), out + row, x0, width);
}

// v_x += m · v_out, the vjp of mask_composite. global (ceil(W/16), H, C).
__kernel void mask_composite_vjp(const int width, const int height,
                                 __global const float* v_out,  // [C, H, W]
                                 __global const float* mask,   // [H, W]
                                 __global float* v_x) {        // [C, H, W] accumulated
  const int x0 = get_global_id(0) * 16, y = get_global_id(1), c = get_global_id(2);
  if (x0 >= width) return;
  const size_t plane = (size_t)width * height;
  const size_t row = (size_t)c * plane + (size_t)y * width, mrow = (size_t)y * width;
  const float16 m = load16_padded(mask + mrow, x0, width);
  store16_clipped(load16_padded(v_x + row, x0, width) + m * load16_padded(v_out + row, x0, width), v_x + row, x0,
                  width);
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
