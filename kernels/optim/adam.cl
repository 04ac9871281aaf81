// Adam over one parameter group (a range of a flat float buffer), PyTorch's bias-corrected form:
//   m ← β1 m + (1 − β1) g,  v ← β2 v + (1 − β2) g²,  p ← p − (lr / bc1) · m / (√v / √bc2 + eps),
// sixteen parameters per work-item in float16 lanes with a scalar tail; and the finite check that
// runs over every group's gradient before any step is applied. Partners: host/ops/optim/adam.cpp,
// host/ref/optim/adam.cpp (reference), tests/ops/test_optim_adam.cpp.
#include "common/defs.clh"

__kernel void adam_step(const uint offset,         // first parameter of the group
                        const uint count,          // parameters in the group
                        const float step_size,     // lr / (1 − β1^t)
                        const float inv_sqrt_bc2,  // 1 / √(1 − β2^t)
                        const float beta1, const float beta2, const float eps,
                        __global float* params,       // [total]
                        __global const float* grads,  // [total]
                        __global float* m,            // [total] first moment
                        __global float* v) {          // [total] second moment
  const uint i0 = (uint)get_global_id(0) * 16u;
  if (i0 >= count) return;
  const uint at = offset + i0;
  if (i0 + 16u <= count) {
    const float16 g = vload16(0, grads + at);
    const float16 mm = mad((float16)(beta1), vload16(0, m + at), (float16)(1.0f - beta1) * g);
    const float16 vv = mad((float16)(beta2), vload16(0, v + at), (float16)(1.0f - beta2) * g * g);
    const float16 p = vload16(0, params + at) - step_size * mm / mad(sqrt(vv), (float16)(inv_sqrt_bc2), (float16)(eps));
    vstore16(mm, 0, m + at);
    vstore16(vv, 0, v + at);
    vstore16(p, 0, params + at);
  } else {
    for (uint i = at; i < offset + count; ++i) {
      const float g = grads[i];
      const float mm = mad(beta1, m[i], (1.0f - beta1) * g);
      const float vv = mad(beta2, v[i], (1.0f - beta2) * g * g);
      m[i] = mm;
      v[i] = vv;
      params[i] -= step_size * mm / mad(sqrt(vv), inv_sqrt_bc2, eps);
    }
  }
}

// flags[index] |= 1 when any of grads[offset .. offset + count) is NaN or ±Inf.
__kernel void check_finite(const uint offset, const uint count,
                           __global const float* x,  // [total]
                           __global int* flags,      // [groups]
                           const uint index) {
  const uint i0 = (uint)get_global_id(0) * 16u;
  if (i0 >= count) return;
  int bad = 0;
  if (i0 + 16u <= count) {
    const float16 g = vload16(0, x + offset + i0);
    bad = any(isnan(g) || isinf(g));
  } else {
    for (uint i = offset + i0; i < offset + count; ++i) bad |= isnan(x[i]) || isinf(x[i]);
  }
  if (bad) atomic_or(flags + index, 1);
}
