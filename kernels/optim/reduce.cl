// Deterministic sums without float atomics, pass one of two: each work-group folds a fixed stride
// pattern of float16 vectors into one partial in a fixed order (local-memory tree); the host sums the
// partials in double. Same n, same partials, bit for bit. Partners: host/ops/optim/reduce.cpp.
#include "common/defs.clh"
#include "common/lane_sum.clh"

#ifndef REDUCE_WG
#define REDUCE_WG 64
#endif

#define REDUCE_KERNEL(NAME, MAP_V, MAP_S)                                    \
  __kernel __attribute__((reqd_work_group_size(REDUCE_WG, 1, 1))) void NAME( \
      const uint n,               /* elements to sum */                      \
      const uint offset,          /* first element */                        \
      __global const float* x,    /* [offset + n] */                         \
      __global float* partials) { /* [groups] out */                         \
    __local float l_sum[REDUCE_WG];                                          \
    const uint lid = get_local_id(0);                                        \
    const uint stride = get_global_size(0);                                  \
    const uint vecs = n / 16u;                                               \
    __global const float* base = x + offset;                                 \
    float16 acc = (float16)(0.0f);                                           \
    for (uint v = get_global_id(0); v < vecs; v += stride) {                 \
      const float16 a = vload16(v, base);                                    \
      acc += MAP_V(a);                                                       \
    }                                                                        \
    float s = 0.0f;                                                          \
    for (uint i = vecs * 16u + get_global_id(0); i < n; i += stride) {       \
      const float a = base[i];                                               \
      s += MAP_S(a);                                                         \
    }                                                                        \
    l_sum[lid] = s + lane_sum16(acc);                                        \
    barrier(CLK_LOCAL_MEM_FENCE);                                            \
    for (uint w = REDUCE_WG / 2u; w > 0u; w >>= 1) {                         \
      if (lid < w) l_sum[lid] += l_sum[lid + w];                             \
      barrier(CLK_LOCAL_MEM_FENCE);                                          \
    }                                                                        \
    if (lid == 0u) partials[get_group_id(0)] = l_sum[0];                     \
  }

#define IDENT(a) (a)
#define SQUARE(a) ((a) * (a))

REDUCE_KERNEL(reduce_sum, IDENT, IDENT)
REDUCE_KERNEL(reduce_sum_squares, SQUARE, SQUARE)
