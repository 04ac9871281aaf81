// Exclusive prefix sum of uints in three launches, with no inter-work-group communication inside a
// launch (PoCL gives no forward-progress guarantee between groups): per-chunk sums, a serial scan of
// the chunk sums, and a per-chunk pass that writes the prefixes. Each work-item owns one chunk and
// walks it serially, which on CPU devices streams memory at full speed.
// Partners: host/ops/sort/scan.cpp, tests/ops/test_scan.cpp.

__kernel void scan_chunk_sums(const uint n, const uint chunk,
                              __global const uint* in,  // [n]
                              __global uint* sums) {    // [chunks]
  const uint b = get_global_id(0);
  const uint begin = b * chunk;
  if (begin >= n) {
    sums[b] = 0u;
    return;
  }
  const uint end = min(n, begin + chunk);
  uint acc = 0u;
  for (uint i = begin; i < end; ++i) acc += in[i];
  sums[b] = acc;
}

// One work-item: sums[i] <- Σ_{k<i} sums[k]; total[0] <- Σ sums.
__kernel void scan_chunk_offsets(const uint chunks,
                                 __global uint* sums,     // [chunks]
                                 __global uint* total) {  // [1]
  if (get_global_id(0) != 0) return;
  uint acc = 0u;
  for (uint i = 0; i < chunks; ++i) {
    const uint s = sums[i];
    sums[i] = acc;
    acc += s;
  }
  total[0] = acc;
}

__kernel void scan_apply(const uint n, const uint chunk,
                         __global const uint* in,    // [n]
                         __global const uint* sums,  // [chunks] chunk offsets
                         __global uint* out) {       // [n] exclusive prefix sums (may alias in)
  const uint b = get_global_id(0);
  const uint begin = b * chunk;
  if (begin >= n) return;
  const uint end = min(n, begin + chunk);
  uint acc = sums[b];
  for (uint i = begin; i < end; ++i) {
    const uint v = in[i];
    out[i] = acc;
    acc += v;
  }
}
