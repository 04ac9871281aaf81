// A square window of a planar image and the vjp of taking it: the released code scores LPIPS on a few
// windows inside the agent's mask rather than on the whole frame (bigs/utils/sampler.py). Sixteen
// window pixels per work-item in float16 lanes; a window's left edge is not 16-aligned in the image, so
// the image side goes through row16's unaligned load and clipped store. Partners:
// host/ops/loss/image_patch.cpp, host/ref/loss/losses.cpp (image_patch), tests/ops/test_image_patch.cpp.
#include "common/defs.clh"
#include "common/row16.clh"

// patch[c, y, x] = image[c, y0 + y, x0 + x]. global (ceil(S/16), S, C); the window lies inside the image.
__kernel void image_patch_crop(const int width, const int height, const int size, const int x0, const int y0,
                               __global const float* image,  // [C, H, W]
                               __global float* patch) {      // [C, S, S]
  const int px = get_global_id(0) * 16, y = get_global_id(1), c = get_global_id(2);
  if (px >= size) return;
  const size_t src = ((size_t)c * height + (size_t)(y0 + y)) * width + (size_t)x0;
  const size_t dst = ((size_t)c * size + (size_t)y) * size;
  // Lanes past the window's right edge read image pixels (or zeros past the row) and are not stored.
  store16_clipped(load16_padded(image + src, px, width - x0), patch + dst, px, size);
}

// v_image[c, y0 + y, x0 + x] += v_patch[c, y, x]. global (ceil(S/16), S, C). Windows are added one
// launch after another (an in-order queue), so overlapping windows need no atomics.
__kernel void image_patch_add(const int width, const int height, const int size, const int x0, const int y0,
                              __global const float* v_patch,  // [C, S, S]
                              __global float* v_image) {      // [C, H, W] accumulated
  const int px = get_global_id(0) * 16, y = get_global_id(1), c = get_global_id(2);
  if (px >= size) return;
  __global float* row = v_image + ((size_t)c * height + (size_t)(y0 + y)) * width + (size_t)x0;
  const size_t src = ((size_t)c * size + (size_t)y) * size;
  const float16 sum = load16_padded(row, px, size) + load16_padded(v_patch + src, px, size);
  store16_clipped(sum, row, px, size);
}
