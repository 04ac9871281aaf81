// Masked SSIM loss, forward and backward, as separable 11-tap Gaussian window passes with zero
// padding (conv2d with padding = 5, as in the common PyTorch ssim). Work-items hold 16 consecutive
// pixels of one row in float16 lanes; a ragged row end takes the padded-load path.
//   ssim_products: x, y, x², y², xy            ssim_blur_h / ssim_blur_v: the window, per plane
//   ssim_map: SSIM per pixel and the per-pixel coefficients (a, b, c) of its vjp, so that
//             dL/dx = G∗a + 2x·(G∗b) + y·(G∗c)   (G symmetric: the window is its own adjoint)
//   ssim_grad: that combination, accumulated into the gradient image.
// Derivation in docs/losses.md. Partners: host/ops/loss/ssim.cpp, host/ref/loss/losses.cpp.
#include "common/defs.clh"
#include "common/row16.clh"

#define RADIUS 5
#define TAPS 11

// global (ceil(W/16), H, C): out planes q*C + c for q in (x, y, xx, yy, xy).
__kernel void ssim_products(const int width, const int height,
                            __global const float* pred,  // [C, H, W]
                            __global const float* gt,    // [C, H, W]
                            __global float* out) {       // [5, C, H, W]
  const int x0 = get_global_id(0) * 16, y = get_global_id(1), c = get_global_id(2);
  if (x0 >= width) return;
  const size_t plane = (size_t)width * height, chans = get_global_size(2);
  const size_t row = (size_t)c * plane + (size_t)y * width;
  const float16 a = load16_padded(pred + row, x0, width), b = load16_padded(gt + row, x0, width);
  store16_clipped(a, out + row, x0, width);
  store16_clipped(b, out + chans * plane + row, x0, width);
  store16_clipped(a * a, out + 2 * chans * plane + row, x0, width);
  store16_clipped(b * b, out + 3 * chans * plane + row, x0, width);
  store16_clipped(a * b, out + 4 * chans * plane + row, x0, width);
}

// global (ceil(W/16), H, planes): horizontal window.
__kernel void ssim_blur_h(const int width, const int height,
                          __constant float* win,     // [11]
                          __global const float* in,  // [planes, H, W]
                          __global float* out) {     // [planes, H, W]
  const int x0 = get_global_id(0) * 16, y = get_global_id(1), p = get_global_id(2);
  if (x0 >= width) return;
  const size_t row = ((size_t)p * height + y) * width;
  float16 acc = (float16)(0.0f);
  for (int k = 0; k < TAPS; ++k) acc = mad((float16)(win[k]), load16_padded(in + row, x0 + k - RADIUS, width), acc);
  store16_clipped(acc, out + row, x0, width);
}

// global (ceil(W/16), H, planes): vertical window.
__kernel void ssim_blur_v(const int width, const int height,
                          __constant float* win,     // [11]
                          __global const float* in,  // [planes, H, W]
                          __global float* out) {     // [planes, H, W]
  const int x0 = get_global_id(0) * 16, y = get_global_id(1), p = get_global_id(2);
  if (x0 >= width) return;
  const size_t plane = (size_t)p * height * width;
  float16 acc = (float16)(0.0f);
  for (int k = 0; k < TAPS; ++k) {
    const int yy = y + k - RADIUS;
    if (yy < 0 || yy >= height) continue;
    acc = mad((float16)(win[k]), load16_padded(in + plane + (size_t)yy * width, x0, width), acc);
  }
  store16_clipped(acc, out + plane + (size_t)y * width, x0, width);
}

// global (ceil(W/16), H, C). With A1 = 2 μx μy + C1, A2 = 2 σxy + C2, B1 = μx² + μy² + C1,
// B2 = σx² + σy² + C2 and s = A1 A2 / (B1 B2) written in the raw moments (μx, E[x²], E[xy]):
//   ∂s/∂μx = s (2μy/A1 − 2μx/B1 + 2μx/B2 − 2μy/A2),  ∂s/∂E[x²] = −s/B2,  ∂s/∂E[xy] = 2s/A2,
// each scaled by g = gscale · m(p) (gscale = −1 / (C Σm), the loss's derivative in s); with
// r = 1 / (B1 B2): ∂s/∂μx = 2μy r (A2 − A1) + 2μx s (1/B2 − 1/B1) and ∂s/∂E[xy] = 2 A1 r.
__kernel void ssim_map(const int width, const int height, const float c1, const float c2, const float gscale,
                       __global const float* mom,   // [5, C, H, W] window moments μx, μy, E[x²], E[y²], E[xy]
                       __global const float* mask,  // [H, W]
                       __global float* val,         // [C, H, W] out: m · s
                       __global float* coef) {      // [3, C, H, W] out: a, b, c
  const int x0 = get_global_id(0) * 16, y = get_global_id(1), c = get_global_id(2);
  if (x0 >= width) return;
  const size_t plane = (size_t)width * height, cp = get_global_size(2) * plane;
  const size_t row = (size_t)c * plane + (size_t)y * width;
  const float16 mx = load16_padded(mom + row, x0, width), my = load16_padded(mom + cp + row, x0, width);
  const float16 exx = load16_padded(mom + 2 * cp + row, x0, width), eyy = load16_padded(mom + 3 * cp + row, x0, width);
  const float16 exy = load16_padded(mom + 4 * cp + row, x0, width);
  const float16 m = load16_padded(mask + (size_t)y * width, x0, width);
  const float16 a1 = mad(2.0f * mx, my, (float16)(c1)), a2 = 2.0f * (exy - mx * my) + c2;
  const float16 b1 = mad(mx, mx, mad(my, my, (float16)(c1))), b2 = (exx - mx * mx) + (eyy - my * my) + c2;
  const float16 r = 1.0f / (b1 * b2);
  const float16 s = a1 * a2 * r;
  store16_clipped(m * s, val + row, x0, width);
  // s/A1 and s/A2 are written as A2 r and A1 r: A2 = 2σxy + C2 crosses zero where the images
  // anti-correlate, and s (2μy/A2) would then be 0·∞ = NaN although its limit 2μy A1 r is finite.
  const float16 g = gscale * m;
  store16_clipped(g * (2.0f * my * r * (a2 - a1) + 2.0f * mx * s * (1.0f / b2 - 1.0f / b1)), coef + row, x0, width);
  store16_clipped(-g * s / b2, coef + cp + row, x0, width);
  store16_clipped(2.0f * g * a1 * r, coef + 2 * cp + row, x0, width);
}

// global (ceil(W/16), H, C): grad += weight · (G∗a + 2x G∗b + y G∗c).
__kernel void ssim_grad(const int width, const int height, const float weight,
                        __global const float* pred,   // [C, H, W]
                        __global const float* gt,     // [C, H, W]
                        __global const float* gcoef,  // [3, C, H, W] blurred coefficients
                        __global float* grad) {       // [C, H, W] accumulated
  const int x0 = get_global_id(0) * 16, y = get_global_id(1), c = get_global_id(2);
  if (x0 >= width) return;
  const size_t plane = (size_t)width * height, cp = get_global_size(2) * plane;
  const size_t row = (size_t)c * plane + (size_t)y * width;
  const float16 x = load16_padded(pred + row, x0, width), yv = load16_padded(gt + row, x0, width);
  const float16 d = load16_padded(gcoef + row, x0, width) + 2.0f * x * load16_padded(gcoef + cp + row, x0, width) +
                    yv * load16_padded(gcoef + 2 * cp + row, x0, width);
  store16_clipped(mad((float16)(weight), d, load16_padded(grad + row, x0, width)), grad + row, x0, width);
}
