// y[i] += a * x[i] for i < n, sixteen elements per work-item in float16 lanes (the shape PoCL
// vectorises best), with a scalar tail. Partners: host/ops/util (callers), tests/cl/test_runtime.cpp.
#include "common/defs.clh"

__kernel void axpy(const uint n,             // element count
                   const float a,            //
                   __global const float* x,  // [n]
                   __global float* y) {      // [n]
  const uint base = (uint)get_global_id(0) * 16u;
  if (base >= n) return;
  if (base + 16u <= n) {
    const uint v = base / 16u;
    vstore16(mad((float16)(a), vload16(v, x), vload16(v, y)), v, y);
  } else {
    for (uint i = base; i < n; ++i) y[i] = mad(a, x[i], y[i]);
  }
}
