// Tile binning between projection and compositing: Gaussians are first sorted by depth (N keys),
// then emitted in that order as (tile, emission index) pairs, so one stable sort on the tile id
// alone leaves every tile's list in ascending depth with ties by Gaussian index (contract step 5).
// The emission index e is what the pairs carry: pair_gaussian[e] names the Gaussian, and the
// backward pass writes its per-pair gradient partials at e, contiguous per Gaussian.
// Partners: host/ops/raster/rasterizer.cpp, sort/radix_sort.cl, sort/scan.cl.

__kernel void gather_tile_counts(const uint n,
                                 __global const uint* order,          // [n] Gaussians by depth
                                 __global const uint* tiles_touched,  // [n]
                                 __global uint* counts_sorted) {      // [n]
  const uint s = get_global_id(0);
  if (s < n) counts_sorted[s] = tiles_touched[order[s]];
}

__kernel void emit_tile_keys(const uint n, const uint tiles_x,
                             __global const uint* order,     // [n] Gaussians by depth
                             __global const uint* offsets,   // [n] exclusive scan of counts_sorted
                             __global const int* tile_rect,  // [n, 4] x0, x1, y0, y1
                             __global uint* keys,            // [pairs] out: tile id
                             __global uint* vals,            // [pairs] out: emission index
                             __global uint* pair_gaussian,   // [pairs] out: Gaussian of the pair
                             __global uint* gauss_offset) {  // [n] out: first emission index
  const uint s = get_global_id(0);
  if (s >= n) return;
  const uint g = order[s];
  uint e = offsets[s];
  gauss_offset[g] = e;
  const int4 r = vload4(g, tile_rect);
  for (int ty = r.z; ty < r.w; ++ty)
    for (int tx = r.x; tx < r.y; ++tx) {
      keys[e] = (uint)ty * tiles_x + (uint)tx;
      vals[e] = e;
      pair_gaussian[e] = g;
      ++e;
    }
}

// ranges[t] = [first, last) positions of tile t in the sorted pair list; ranges must be zeroed.
__kernel void tile_ranges(const uint pairs,
                          __global const uint* sorted_keys,  // [pairs]
                          __global uint* ranges) {           // [tiles, 2]
  const uint i = get_global_id(0);
  if (i >= pairs) return;
  const uint t = sorted_keys[i];
  if (i == 0 || sorted_keys[i - 1] != t) ranges[t * 2 + 0] = i;
  if (i == pairs - 1 || sorted_keys[i + 1] != t) ranges[t * 2 + 1] = i + 1;
}
