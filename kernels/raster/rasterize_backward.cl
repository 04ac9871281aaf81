// Backward alpha compositing: the vjp of rasterize_forward.cl. Same tiling and shapes (a work-item
// holds LANES pixels of a row: a whole row in the CPU shape, one pixel in the GPU shape), walking
// each tile's list back to front from where each pixel stopped. With
// S_g the normalised colour behind Gaussian g (S = background behind the last one, then
// S ← α c + (1 − α) S), the pixel colour is C = … + T_g(α_g c_g + (1 − α_g) S_g), so
//   dC/dc_g = α_g T_g,   dC/dα_g = T_g (c_g − S_g),   d(1 − T_final)/dα_g = T_final / (1 − α_g),
// and depth behaves as a colour with background 0. T_g is recovered as T_{g+1} / (1 − α_g).
// α = o·exp(power) below the 0.99 cap (no gradient where the cap binds), power as in the forward.
// Per (Gaussian, work-item) the kernel stages STAGED values (raster_defs.clh: colour, opacity and
// depth partials and three moments of dL/dpower) instead of all the partials: lanes are summed in
// registers (eight at once with RGB) and work-items in local memory in a fixed order (a serial sum
// over the rows in the CPU shape; in the GPU shape over each row's pixels, then over the rows), and
// the row sums give the conic and mean partials (sum_staged_rows); then, per (Gaussian,
// tile) pair, either (default) one partial is written at the pair's emission index and
// sum_gaussian_partials adds a Gaussian's partials in order — bit-identical run to run — or, with
// ATOMIC_ACCUMULATE, it is added straight into the Gaussian's row with one compare-and-swap add
// per value (32-bit integer atomics, which every OpenCL 1.2 device has; the order of the adds, and
// so the last bits, then vary run to run).
// Partners: host/ops/raster/rasterizer.cpp, host/ref/raster/ (reference backward).
#include "raster/composite_common.clh"

#ifdef ATOMIC_ACCUMULATE
// Float add by compare-and-swap on the bits: correct on any OpenCL 1.2 device, without float atomics.
// The first attempt guesses 0 (the host zeroes the rows) instead of reading the value plainly: a
// plain read beside other groups' atomics is a data race in the OpenCL memory model (Oclgrind
// reports it), and a wrong guess costs one retry, since the swap returns the value it found.
inline void atomic_add_float(volatile __global float* p, const float v) {
  volatile __global uint* u = (volatile __global uint*)p;
  uint assumed = 0u, old;
  while ((old = atomic_cmpxchg(u, assumed, as_uint(as_float(assumed) + v))) != assumed) assumed = old;
}
#endif

// Stores zeros as Gaussian k's staged values of a work-item whose pixels it does not touch.
inline void stage_zero(__local float* out) {
#if STAGED == 8
  vstore8((float8)(0.f), 0, out);
#else
  for (int q = 0; q < STAGED; ++q) out[q] = 0.f;
#endif
}

// Sums Gaussian k's staged values over the tile's rows (row r's at p + r * ITEMS_X * STAGED, already
// summed over the row's work-items) into its partials. With dy_r = v − (y_r + 0.5) and the row's
// moments S_m, the partials the per-pixel terms add up to are
//   dL/dconic = (−½ Σ S2, −Σ dy S1, −½ Σ dy² S0),
//   dL/du = −(a Σ S1 + b Σ dy S0),   dL/dv = −(c Σ dy S0 + b Σ S1),
// from dpower/dconic = (−½ dx², −dx dy, −½ dy²) and dpower/du = −(a dx + b dy), dpower/dv = −(c dy + b dx).
inline void sum_staged_rows(__local const float* p, __local const Batch* B, const uint k, const int py0, float* acc) {
  float s[STAGED], dyS0 = 0.f, dyS1 = 0.f, dy2S0 = 0.f;
#if STAGED == 8
  float8 sv = (float8)(0.f);
  for (int r = 0; r < TILE_H; ++r) {
    const float8 x = vload8(0, p + r * ITEMS_X * STAGED);
    const float dy = B->v[k] - ((float)(py0 + r) + 0.5f);
    sv += x;
    dyS0 += dy * x.s5;
    dyS1 += dy * x.s6;
    dy2S0 += dy * dy * x.s5;
  }
  vstore8(sv, 0, s);
#else
  for (int q = 0; q < STAGED; ++q) s[q] = 0.f;
  for (int r = 0; r < TILE_H; ++r) {
    __local const float* x = p + r * ITEMS_X * STAGED;
    const float dy = B->v[k] - ((float)(py0 + r) + 0.5f);
    for (int q = 0; q < STAGED; ++q) s[q] += x[q];
    dyS0 += dy * x[STAGE_S0];
    dyS1 += dy * x[STAGE_S1];
    dy2S0 += dy * dy * x[STAGE_S0];
  }
#endif
  for (int c = 0; c < CHANNELS; ++c) acc[PARTIAL_COLOR + c] = s[STAGE_COLOR + c];
  acc[PARTIAL_OPACITY] = s[STAGE_OPACITY];
  acc[PARTIAL_DEPTH] = s[STAGE_DEPTH];
  acc[PARTIAL_CONIC + 0] = -0.5f * s[STAGE_S2];
  acc[PARTIAL_CONIC + 1] = -dyS1;
  acc[PARTIAL_CONIC + 2] = -0.5f * dy2S0;
  acc[PARTIAL_U] = -(B->ca[k] * s[STAGE_S1] + B->cb[k] * dyS0);
  acc[PARTIAL_V] = -(B->cc[k] * dyS0 + B->cb[k] * s[STAGE_S1]);
}

__kernel void rasterize_backward(const int width, const int height, const uint tiles_x, const int has_v_alpha,
                                 const int has_v_depth,
                                 __global const uint* ranges,         // [tiles, 2]
                                 __global const uint* sorted_vals,    // [pairs]
                                 __global const uint* pair_gaussian,  // [pairs]
                                 __global const float* xy,            // [n, 2]
                                 __global const float* conic,         // [n, 3]
                                 __global const float* opacities,     // [n]
                                 __global const float* depth,         // [n]
                                 __global const float* radius,        // [n, 2]
                                 __global const float* rgb,           // [n, CHANNELS]
                                 __global const float* background,    // [CHANNELS]
                                 __global const float* final_T,       // [H, W]
                                 __global const uint* final_count,    // [H, W]
                                 __global const float* v_color,       // [CHANNELS, H, W] dL/dimage
                                 __global const float* v_alpha,       // [H, W] dL/dalpha (if has_v_alpha)
                                 __global const float* v_depth,       // [H, W] dL/ddepth (if has_v_depth)
                                 __global float* partials) {          // [pairs, PARTIALS] out, or with
                                                                      // ATOMIC_ACCUMULATE [n, PARTIALS] +=
  __local Batch B;
  __local float l_part[BATCH * ITEMS * STAGED];
  const uint tile = get_group_id(1) * tiles_x + get_group_id(0);
  const int row = get_local_id(1);
  const int item = row * ITEMS_X + (int)get_local_id(0);
  const int py = (int)get_group_id(1) * TILE_H + row;
  const int px0 = (int)get_group_id(0) * TILE_W + (int)get_local_id(0) * LANES;
  const float fy = (float)py + 0.5f;
  const floatW fxw = (floatW)((float)px0) + LANE_OFFSETS;
  const uint start = ranges[tile * 2 + 0], end = ranges[tile * 2 + 1];

  const intW inside = MASK(LANE_INDEX + px0 < width) & (intW)(py < height ? -1 : 0);
  floatW T_fin = (floatW)(1.f), dA = (floatW)(0.f), dD = (floatW)(0.f);
  floatW dC[CHANNELS], S[CHANNELS];
  intW count = (intW)(0);
  if (py < height && px0 < width) {
    const size_t plane = (size_t)width * (size_t)height;
    const size_t base = (size_t)py * (size_t)width + (size_t)px0;
    float tmp[LANES];
    uint cnt[LANES];
    const int lanes = min(LANES, width - px0);
    for (int l = 0; l < LANES; ++l) {
      tmp[l] = l < lanes ? final_T[base + l] : 1.f;
      cnt[l] = l < lanes ? final_count[base + l] : 0u;
    }
    T_fin = vloadW(0, tmp);
    count = as_intW(vloadW(0, cnt));
    for (int c = 0; c < CHANNELS; ++c) {
      for (int l = 0; l < LANES; ++l) tmp[l] = l < lanes ? v_color[c * plane + base + l] : 0.f;
      dC[c] = vloadW(0, tmp);
    }
    if (has_v_alpha) {
      for (int l = 0; l < LANES; ++l) tmp[l] = l < lanes ? v_alpha[base + l] : 0.f;
      dA = vloadW(0, tmp);
    }
    if (has_v_depth) {
      for (int l = 0; l < LANES; ++l) tmp[l] = l < lanes ? v_depth[base + l] : 0.f;
      dD = vloadW(0, tmp);
    }
  } else {
    for (int c = 0; c < CHANNELS; ++c) dC[c] = (floatW)(0.f);
  }
  for (int c = 0; c < CHANNELS; ++c) S[c] = (floatW)(background[c]);
  floatW Sz = (floatW)(0.f);
  floatW T = T_fin;
  count = select((intW)(0), count, inside);

  // Only the list prefix some pixel of the tile composited needs work (the forward pass stops at
  // saturation, typically after a small fraction of a tile's list); pairs past it get zero partials.
  __local int l_max[ITEMS];
  CHECK_LOCAL_LAYOUT(sizeof(B) + sizeof(l_part) + sizeof(l_max),
                     HANDSPLAT_BACKWARD_LOCAL_WORDS(BATCH, ITEMS_X, ITEMS, CHANNELS));
  int lane_count[LANES];
  vstoreW(count, 0, lane_count);
  int item_max = 0;
  for (int l = 0; l < LANES; ++l) item_max = max(item_max, lane_count[l]);
  l_max[item] = item_max;
  barrier(CLK_LOCAL_MEM_FENCE);
  uint used = 0;
  for (int r = 0; r < ITEMS; ++r) used = max(used, (uint)l_max[r]);
  const uint len = min(end - start, used);
#ifndef ATOMIC_ACCUMULATE
  for (uint k = len + (uint)item; k < end - start; k += ITEMS) {
    __global float* dst = partials + (size_t)sorted_vals[start + k] * PARTIALS;
    for (int q = 0; q < PARTIALS; ++q) dst[q] = 0.f;
  }
#endif
  // Batches from the back of that prefix; the first batch may be partial so later ones align.
  const uint batches = (len + BATCH - 1) / BATCH;
  for (uint bi = batches; bi-- > 0;) {
    const uint b0 = start + bi * BATCH;
    const uint nb = min((uint)BATCH, start + len - b0);
    barrier(CLK_LOCAL_MEM_FENCE);
    load_batch(&B, b0, nb, item, (int)get_group_id(0) * TILE_W, (int)get_group_id(1) * TILE_H, sorted_vals,
               pair_gaussian, xy, conic, opacities, depth, radius, rgb);
    barrier(CLK_LOCAL_MEM_FENCE);
    for (uint k = nb; k-- > 0;) {
      __local float* out = l_part + (k * ITEMS + item) * STAGED;
      const int pos = (int)(b0 - start + k);
      const float dy = B.v[k] - fy;
      intW ok = MASK((intW)(pos) < count);
      if (row_skips(&B, k, row, dy, (float)px0) || !anyW(ok)) {
        stage_zero(out);
        continue;
      }
      floatW dx, G, alpha;
      ok &= pair_alpha(&B, k, dy, fxw, &dx, &G, &alpha);
      if (!anyW(ok)) {
        stage_zero(out);
        continue;
      }
      const floatW one_minus = (floatW)(1.f) - alpha;
      const floatW Tg = select(T, T / one_minus, ok);  // transmittance in front of this Gaussian
      const floatW w = select((floatW)(0.f), alpha * Tg, ok);
      floatW v_alpha_px = (floatW)(0.f);
      floatW v_col[CHANNELS];
      for (int c = 0; c < CHANNELS; ++c) {
        const float col = B.col[k * CHANNELS + c];
        v_col[c] = w * dC[c];
        v_alpha_px += ((floatW)(col)-S[c]) * dC[c];
        S[c] = select(S[c], (floatW)(col)*alpha + one_minus * S[c], ok);
      }
      // The alpha term's division is spent only where there is an alpha gradient (a uniform branch);
      // without one it would add T_fin / (1 − α) · 0 = +0, which changes no bit of the sum.
      floatW alpha_term = (floatW)(0.f);
      if (has_v_alpha) alpha_term = T_fin / one_minus * dA;
      v_alpha_px = Tg * (v_alpha_px + ((floatW)(B.z[k]) - Sz) * dD) + alpha_term;
      Sz = select(Sz, (floatW)(B.z[k]) * alpha + one_minus * Sz, ok);
      // No gradient where the cap binds: α is constant there.
      v_alpha_px = select((floatW)(0.f), v_alpha_px, ok & below_alpha_cap(&B, k, G));
      const floatW v_power = v_alpha_px * (floatW)(B.o[k]) * G;
      const floatW v_power_dx = v_power * dx;
#if STAGED == 8
      vstore8(lane_sums8W(v_col[0], v_col[1], v_col[2], v_alpha_px * G, w * dD, v_power, v_power_dx, v_power_dx * dx),
              0, out);
#else
      for (int c = 0; c < CHANNELS; ++c) out[STAGE_COLOR + c] = lane_sumW(v_col[c]);
      out[STAGE_OPACITY] = lane_sumW(v_alpha_px * G);
      out[STAGE_DEPTH] = lane_sumW(w * dD);
      out[STAGE_S0] = lane_sumW(v_power);
      out[STAGE_S1] = lane_sumW(v_power_dx);
      out[STAGE_S2] = lane_sumW(v_power_dx * dx);
#endif
      T = Tg;
    }
    barrier(CLK_LOCAL_MEM_FENCE);
    // Work-items summed in a fixed order: bit-identical run to run.
#if ITEMS_X > 1
    // GPU shape: each row's first work-item sums its row's TILE_W pixels, then one work-item per
    // Gaussian sums the TILE_H row sums: two short serial sums and one extra barrier per batch. (A
    // tree over the 256 pixels needs 8 barriers per batch, which drivers that run a group's
    // work-items as coroutines, such as llvmpipe, pay for dearly.)
    if (get_local_id(0) == 0)
      for (uint k = 0; k < nb; ++k) {
        __local float* first = l_part + (k * ITEMS + item) * STAGED;
        for (int x = 1; x < ITEMS_X; ++x)
          for (int q = 0; q < STAGED; ++q) first[q] += first[x * STAGED + q];
      }
    barrier(CLK_LOCAL_MEM_FENCE);
#endif
    // Then one serial sum over the TILE_H rows per Gaussian (CPU shape: its 16 work-items).
    for (uint k = (uint)item; k < nb; k += ITEMS) {
      float acc[PARTIALS];
      sum_staged_rows(l_part + k * ITEMS * STAGED, &B, k, (int)get_group_id(1) * TILE_H, acc);
#ifdef ATOMIC_ACCUMULATE
      __global float* dst = partials + (size_t)B.g[k] * PARTIALS;  // [n, PARTIALS], zeroed by the host
      for (int q = 0; q < PARTIALS; ++q)
        if (acc[q] != 0.f) atomic_add_float(dst + q, acc[q]);
#else
      __global float* dst = partials + (size_t)B.e[k] * PARTIALS;
      for (int q = 0; q < PARTIALS; ++q) dst[q] = acc[q];
#endif
    }
  }
}
