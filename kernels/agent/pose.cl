// Posing of Gaussians by K blended transforms (LBS for hands with K = 16, a rigid placement for objects
// with K = 1): mean = (Σ w_k A_k) [x; 1], quat = (Σ w_k Q_k) ⊗ q, scale = s · scale; and its vjp, where the
// per-joint gradients Σ_g w_gk (v_T_g, v_qb_g) are per-chunk partials summed in chunk order (no atomics).
// Maths as host/ref/agent/agent_ref.cpp (pose_forward, pose_vjp). Partners: host/ops/agent/agent_ops.cpp,
// tests/ops/test_agent_kernels.cpp.
#include "agent/agent_reduce.clh"

inline float4 qmul(const float4 a, const float4 b) {
  return (float4)(a.x * b.x - a.y * b.y - a.z * b.z - a.w * b.w, a.x * b.y + a.y * b.x + a.z * b.w - a.w * b.z,
                  a.x * b.z - a.y * b.w + a.z * b.x + a.w * b.y, a.x * b.w + a.y * b.z - a.z * b.y + a.w * b.x);
}
inline float4 qconj(const float4 q) { return (float4)(q.x, -q.y, -q.z, -q.w); }

// T (12) and blended quaternion of Gaussian g.
inline float4 blend(const uint g, const int K, __global const float* A, __global const float* Q,
                    __global const float* w, float* T) {
  for (int e = 0; e < 12; ++e) T[e] = 0.f;
  float4 qb = (float4)(0.f);
  for (int k = 0; k < K; ++k) {
    const float wk = w[(size_t)g * K + k];
    for (int e = 0; e < 12; ++e) T[e] = mad(wk, A[k * 12 + e], T[e]);
    qb += wk * vload4(k, Q);
  }
  return qb;
}

__kernel void pose_forward(const uint n, const int K, const float scale,
                           __global const float* A,          // [K, 12] 3x4 row-major
                           __global const float* Q,          // [K, 4] (w, x, y, z)
                           __global const float* x,          // [n, 3] canonical centres
                           __global const float* q,          // [n, 4] canonical rotations
                           __global const float* scales_in,  // [n, 3]
                           __global const float* w,          // [n, K] weights
                           __global float* means,            // [n, 3] out
                           __global float* quats,            // [n, 4] out
                           __global float* scales) {         // [n, 3] out
  const uint g = get_global_id(0);
  if (g >= n) return;
  float T[12];
  const float4 qb = blend(g, K, A, Q, w, T);
  const float3 p = vload3(g, x);
  vstore3((float3)(T[0] * p.x + T[1] * p.y + T[2] * p.z + T[3], T[4] * p.x + T[5] * p.y + T[6] * p.z + T[7],
                   T[8] * p.x + T[9] * p.y + T[10] * p.z + T[11]),
          g, means);
  vstore4(qmul(qb, vload4(g, q)), g, quats);
  vstore3(scale * vload3(g, scales_in), g, scales);
}

// Per-Gaussian gradients plus v_T [n, 16] = (v_T 3x4, v_qb) for the per-joint reduction.
__kernel void pose_backward(const uint n, const int K, const float scale, __global const float* A,
                            __global const float* Q,                           // [K, 12], [K, 4]
                            __global const float* x, __global const float* q,  // [n, 3], [n, 4]
                            __global const float* w,                           // [n, K]
                            __global const float* v_means,                     // [n, 3]
                            __global const float* v_quats,                     // [n, 4]
                            __global const float* v_scales,                    // [n, 3]
                            __global float* v_x, __global float* v_q,          // [n, 3], [n, 4] out
                            __global float* v_scales_in,                       // [n, 3] out
                            __global float* v_w,                               // [n, K] out
                            __global float* v_T) {                             // [n, 16] out
  const uint g = get_global_id(0);
  if (g >= n) return;
  float T[12];
  const float4 qb = blend(g, K, A, Q, w, T);
  const float3 p = vload3(g, x);
  const float3 vm = vload3(g, v_means);
  const float xh[4] = {p.x, p.y, p.z, 1.f};
  const float vmr[3] = {vm.x, vm.y, vm.z};
  float vt[16];
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) vt[4 * r + c] = vmr[r] * xh[c];
  vstore3((float3)(T[0] * vm.x + T[4] * vm.y + T[8] * vm.z, T[1] * vm.x + T[5] * vm.y + T[9] * vm.z,
                   T[2] * vm.x + T[6] * vm.y + T[10] * vm.z),
          g, v_x);
  // d(a ⊗ b): v_a = v ⊗ b̄, v_b = ā ⊗ v.
  const float4 vq = vload4(g, v_quats);
  const float4 vqb = qmul(vq, qconj(vload4(g, q)));
  vstore4(qmul(qconj(qb), vq), g, v_q);
  vstore3(scale * vload3(g, v_scales), g, v_scales_in);
  vt[12] = vqb.x;
  vt[13] = vqb.y;
  vt[14] = vqb.z;
  vt[15] = vqb.w;
  for (int k = 0; k < K; ++k) {
    float d = 0.f;
    for (int e = 0; e < 12; ++e) d = mad(vt[e], A[k * 12 + e], d);
    d += dot(vqb, vload4(k, Q));
    v_w[(size_t)g * K + k] = d;
  }
  for (int e = 0; e < 16; ++e) v_T[(size_t)g * 16 + e] = vt[e];
}

// partials[chunk, k, e] = Σ_{g in chunk} w[g, k] v_T[g, e]; global (16, K, chunks).
__kernel void pose_joint_partials(const uint n, const int K, const uint chunk,
                                  __global const float* w,     // [n, K]
                                  __global const float* v_T,   // [n, 16]
                                  __global float* partials) {  // [chunks, K, 16] out
  const int e = get_global_id(0);
  const int k = get_global_id(1);
  const uint c = get_global_id(2);
  if (e >= 16 || k >= K) return;
  const uint g0 = c * chunk, g1 = min(n, g0 + chunk);
  float s = 0.f;
  for (uint g = g0; g < g1; ++g) s = mad(w[(size_t)g * K + k], v_T[(size_t)g * 16 + e], s);
  partials[((size_t)c * K + k) * 16 + e] = s;
}

// out[j] = Σ_c partials[c, j] in order of c: the per-joint gradients from pose_joint_partials.
__kernel void sum_chunks(const uint m, const uint chunks,
                         __global const float* partials,  // [chunks, m]
                         __global float* out) {           // [m]
  const uint j = get_global_id(0);
  if (j >= m) return;
  out[j] = sum_chunks_at(partials, m, chunks, j);
}
