// One pass of a stable LSD radix sort of (uint key, uint value) pairs on the digit
// (key >> shift) & (RADIX - 1): per-chunk digit histograms laid out digit-major
// (hist[d * chunks + b]) so that one exclusive scan of the whole table yields every chunk's output
// offset per digit; then each chunk scatters its elements serially, which keeps the sort stable.
// Partners: host/ops/sort/radix_sort.cpp, sort/scan.cl, tests/ops/test_radix_sort.cpp.

__kernel void radix_histogram(const uint n, const uint chunk, const uint shift, const uint radix,
                              __global const uint* keys,  // [n]
                              __global uint* hist) {      // [radix, chunks]
  const uint b = get_global_id(0);
  const uint chunks = get_global_size(0);
  for (uint d = 0; d < radix; ++d) hist[d * chunks + b] = 0u;
  const uint begin = b * chunk;
  if (begin >= n) return;
  const uint end = min(n, begin + chunk);
  const uint mask = radix - 1u;
  for (uint i = begin; i < end; ++i) hist[((keys[i] >> shift) & mask) * chunks + b] += 1u;
}

__kernel void radix_scatter(const uint n, const uint chunk, const uint shift, const uint radix,
                            __global const uint* keys_in,    // [n]
                            __global const uint* vals_in,    // [n]
                            __global uint* offsets,          // [radix, chunks] scanned hist; consumed
                            __global uint* keys_out,         // [n]
                            __global uint* vals_out) {       // [n]
  const uint b = get_global_id(0);
  const uint chunks = get_global_size(0);
  const uint begin = b * chunk;
  if (begin >= n) return;
  const uint end = min(n, begin + chunk);
  const uint mask = radix - 1u;
  for (uint i = begin; i < end; ++i) {
    const uint k = keys_in[i];
    const uint slot = ((k >> shift) & mask) * chunks + b;
    const uint dst = offsets[slot];
    offsets[slot] = dst + 1u;
    keys_out[dst] = k;
    vals_out[dst] = vals_in[i];
  }
}

// values[i] = i: the identity permutation a key-only sort starts from.
__kernel void iota(const uint n, __global uint* out) {
  const uint i = get_global_id(0);
  if (i < n) out[i] = i;
}
