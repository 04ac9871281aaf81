// Forward alpha compositing (contract steps 5-7): one work-group per tile of TILE_W x TILE_H
// pixels; each work-item holds LANES pixels of a row in the lanes of a float vector (raster_defs.clh:
// LANES == TILE_W, one work-item per row, runs the inner loop on PoCL's SIMD registers; LANES == 1,
// one work-item per pixel, is the GPU shape). Gaussians arrive depth-sorted per tile and are staged
// in local memory BATCH at a time. Besides the image it stores, per pixel, the final transmittance
// and how far into the tile's list the pixel composited (what the backward pass starts from).
// Partners: host/ops/raster/rasterizer.cpp, raster/rasterize_backward.cl, host/ref/raster/.
#include "raster/composite_common.clh"

__kernel void rasterize_forward(const int width, const int height, const uint tiles_x,
                                __global const uint* ranges,         // [tiles, 2]
                                __global const uint* sorted_vals,    // [pairs] emission index
                                __global const uint* pair_gaussian,  // [pairs]
                                __global const float* xy,            // [n, 2]
                                __global const float* conic,         // [n, 3]
                                __global const float* opacities,     // [n]
                                __global const float* depth,         // [n]
                                __global const float* radius,        // [n, 2]
                                __global const float* rgb,           // [n, CHANNELS]
                                __global const float* background,    // [CHANNELS]
                                __global float* out_color,           // [CHANNELS, H, W]
                                __global float* out_alpha,           // [H, W]
                                __global float* out_depth,           // [H, W]
                                __global float* out_T,               // [H, W] final transmittance
                                __global uint* out_count) {          // [H, W] list positions walked
  __local Batch B;
  const uint tile = get_group_id(1) * tiles_x + get_group_id(0);
  const int row = get_local_id(1);
  const int item = row * ITEMS_X + (int)get_local_id(0);
  const int py = (int)get_group_id(1) * TILE_H + row;
  const int px0 = (int)get_group_id(0) * TILE_W + (int)get_local_id(0) * LANES;
#if ITEMS_X == 1
  __local int l_busy[ITEMS];  // per row: any pixel still compositing
#else
  // With many work-items a flag set by atomic_or beats reading every item's flag. Two flags in
  // turn: the one for the next batch is cleared while this one is read, a barrier after its last
  // read and before its next use.
  __local int l_busy[2];
  int flag = 0;
  if (item == 0) l_busy[0] = 0;
  barrier(CLK_LOCAL_MEM_FENCE);
#endif
  CHECK_LOCAL_LAYOUT(sizeof(B) + sizeof(l_busy), HANDSPLAT_FORWARD_LOCAL_WORDS(BATCH, ITEMS_X, ITEMS, CHANNELS));
  const float fy = (float)py + 0.5f;
  const floatW fxw = (floatW)((float)px0) + LANE_OFFSETS;
  const uint start = ranges[tile * 2 + 0], end = ranges[tile * 2 + 1];

  intW active = MASK(LANE_INDEX + px0 < width) & (intW)(py < height ? -1 : 0);
  floatW T = (floatW)(1.f);
  floatW C[CHANNELS];
  for (int c = 0; c < CHANNELS; ++c) C[c] = (floatW)(0.f);
  floatW D = (floatW)(0.f);
  intW count = (intW)(0);

  for (uint b0 = start; b0 < end; b0 += BATCH) {
    // The whole tile stops once every row has saturated; the decision must be uniform because
    // every work-item has to reach the same barriers.
#if ITEMS_X == 1
    l_busy[item] = anyW(active);
    barrier(CLK_LOCAL_MEM_FENCE);
    int busy = 0;
    for (int r = 0; r < ITEMS; ++r) busy |= l_busy[r];
#else
    if (anyW(active)) atomic_or(&l_busy[flag], 1);
    barrier(CLK_LOCAL_MEM_FENCE);
    const int busy = l_busy[flag];
    if (item == 0) l_busy[flag ^ 1] = 0;
    flag ^= 1;
#endif
    if (!busy) break;
    const uint nb = min((uint)BATCH, end - b0);
    load_batch(&B, b0, nb, item, (int)get_group_id(0) * TILE_W, (int)get_group_id(1) * TILE_H, sorted_vals,
               pair_gaussian, xy, conic, opacities, depth, radius, rgb);
    barrier(CLK_LOCAL_MEM_FENCE);
    if (!anyW(active)) continue;
    for (uint k = 0; k < nb; ++k) {
      const float dy = B.v[k] - fy;
      if (row_skips(&B, k, row, dy, (float)px0)) continue;
      floatW dx, G, alpha;
      intW ok = active & pair_alpha(&B, k, dy, fxw, &dx, &G, &alpha);
      if (!anyW(ok)) continue;
      const floatW next_T = T * ((floatW)(1.f) - alpha);
      const intW saturated = ok & MASK(next_T < (floatW)(HANDSPLAT_T_MIN));
      active &= ~saturated;
      ok &= ~saturated;
      const floatW w = select((floatW)(0.f), alpha * T, ok);
      for (int c = 0; c < CHANNELS; ++c) C[c] += (floatW)(B.col[k * CHANNELS + c]) * w;
      D += (floatW)(B.z[k]) * w;
      T = select(T, next_T, ok);
      count = select(count, (intW)((int)(b0 - start + k + 1)), ok);
      if (!anyW(active)) break;
    }
  }

  if (py >= height) return;
  const size_t plane = (size_t)width * (size_t)height;
  const size_t base = (size_t)py * (size_t)width + (size_t)px0;
  floatW rgb_out[CHANNELS];
  for (int c = 0; c < CHANNELS; ++c) rgb_out[c] = C[c] + T * (floatW)(background[c]);
  if (px0 + LANES <= width) {
    for (int c = 0; c < CHANNELS; ++c) vstoreW(rgb_out[c], 0, out_color + c * plane + base);
    vstoreW((floatW)(1.f) - T, 0, out_alpha + base);
    vstoreW(D, 0, out_depth + base);
    vstoreW(T, 0, out_T + base);
    vstoreW(as_uintW(count), 0, out_count + base);
  } else {
    // Ragged right edge: scalar stores for the lanes inside the image.
    float tmp[LANES];
    int cnt[LANES];
    const int lanes = width - px0;
    for (int c = 0; c < CHANNELS; ++c) {
      vstoreW(rgb_out[c], 0, tmp);
      for (int l = 0; l < lanes; ++l) out_color[c * plane + base + l] = tmp[l];
    }
    vstoreW((floatW)(1.f) - T, 0, tmp);
    for (int l = 0; l < lanes; ++l) out_alpha[base + l] = tmp[l];
    vstoreW(D, 0, tmp);
    for (int l = 0; l < lanes; ++l) out_depth[base + l] = tmp[l];
    vstoreW(T, 0, tmp);
    for (int l = 0; l < lanes; ++l) out_T[base + l] = tmp[l];
    vstoreW(count, 0, cnt);
    for (int l = 0; l < lanes; ++l) out_count[base + l] = (uint)cnt[l];
  }
}
