// One pass of a stable LSD radix sort of (uint key, uint value) pairs on the digit
// (key >> shift) & (RADIX - 1): per-chunk digit histograms laid out digit-major
// (hist[d * chunks + b]) so that one exclusive scan of the whole table yields every chunk's output
// offset per digit; then each chunk scatters its elements serially, which keeps the sort stable.
// With DIGIT_TABLE_LOCAL (the default; the host sets it with MAX_RADIX) each chunk counts and
// hands out offsets in a table of its own in local memory, written once and read once per pass;
// without it every element read-modifies-writes the global table at a stride of `chunks` entries
// (kept for the benchmark that measures the difference).
// Partners: host/ops/sort/radix_sort.cpp, sort/scan.cl, tests/ops/test_radix_sort.cpp.

#ifdef DIGIT_TABLE_LOCAL
// One work-item per work-group (the chunks run serially inside), so the table is private to it.
__kernel void radix_histogram(const uint n, const uint chunk, const uint shift, const uint radix,
                              __global const uint* keys,  // [n]
                              __global uint* hist) {      // [radix, chunks]
  __local uint l_count[MAX_RADIX];
  const uint b = get_global_id(0);
  const uint chunks = get_global_size(0);
  for (uint d = 0; d < radix; ++d) l_count[d] = 0u;
  const uint begin = b * chunk;
  const uint end = min(n, begin + chunk);
  const uint mask = radix - 1u;
  for (uint i = begin; i < end; ++i) l_count[(keys[i] >> shift) & mask] += 1u;
  for (uint d = 0; d < radix; ++d) hist[d * chunks + b] = l_count[d];
}

__kernel void radix_scatter(const uint n, const uint chunk, const uint shift, const uint radix,
                            __global const uint* keys_in,  // [n]
                            __global const uint* vals_in,  // [n]
                            __global const uint* offsets,  // [radix, chunks] scanned hist
                            __global uint* keys_out,       // [n]
                            __global uint* vals_out) {     // [n]
  __local uint l_next[MAX_RADIX];
  const uint b = get_global_id(0);
  const uint chunks = get_global_size(0);
  const uint begin = b * chunk;
  if (begin >= n) return;
  const uint end = min(n, begin + chunk);
  const uint mask = radix - 1u;
  for (uint d = 0; d < radix; ++d) l_next[d] = offsets[d * chunks + b];
  for (uint i = begin; i < end; ++i) {
    const uint k = keys_in[i];
    const uint dst = l_next[(k >> shift) & mask]++;
    keys_out[dst] = k;
    vals_out[dst] = vals_in[i];
  }
}
#else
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
                            __global const uint* keys_in,  // [n]
                            __global const uint* vals_in,  // [n]
                            __global uint* offsets,        // [radix, chunks] scanned hist; consumed
                            __global uint* keys_out,       // [n]
                            __global uint* vals_out) {     // [n]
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
#endif

// values[i] = i: the identity permutation a key-only sort starts from.
__kernel void iota(const uint n, __global uint* out) {
  const uint i = get_global_id(0);
  if (i < n) out[i] = i;
}
