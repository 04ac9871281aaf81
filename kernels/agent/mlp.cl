// One dense layer y = act(W x + b) over Gaussians held feature-major ([features, n_pad], n_pad a
// multiple of 16), each work-item computing one output for 16 Gaussians in float16 lanes, and its vjp:
// v_x by the same lane scheme through Wᵀ, v_W and v_b as per-chunk partials summed in chunk order
// (deterministic, no atomics). GELU is the tanh form, as host/ref/agent/agent_ref.cpp.
// Partners: host/ops/agent/agent_ops.cpp (Dense), tests/ops/test_agent_kernels.cpp, bench/bench_agent.cpp.
#include "agent/agent_reduce.clh"

#define GELU_K 0.7978845608028654f  // √(2/π)

inline float16 gelu16(const float16 z) { return 0.5f * z * (1.f + tanh(GELU_K * (z + 0.044715f * z * z * z))); }
inline float16 gelu16_grad(const float16 z) {
  const float16 t = tanh(GELU_K * (z + 0.044715f * z * z * z));
  return 0.5f * (1.f + t) + 0.5f * z * (1.f - t * t) * GELU_K * (1.f + 3.f * 0.044715f * z * z);
}

// global (out, n_pad / 16). z keeps the pre-activation for the backward pass.
__kernel void dense_forward(const uint n_pad, const int in, const int out, const int act,
                            __global const float* x,  // [in, n_pad]
                            __global const float* W,  // [out, in]
                            __global const float* b,  // [out]
                            __global float* z,        // [out, n_pad] out: pre-activation
                            __global float* y) {      // [out, n_pad] out
  const int o = get_global_id(0);
  const uint blk = get_global_id(1);
  if (o >= out || blk * 16 >= n_pad) return;
  __global const float* w = W + (size_t)o * in;
  float16 acc = (float16)(b[o]);
  for (int i = 0; i < in; ++i) acc = mad(vload16(blk, x + (size_t)i * n_pad), (float16)(w[i]), acc);
  vstore16(acc, blk, z + (size_t)o * n_pad);
  vstore16(act ? gelu16(acc) : acc, blk, y + (size_t)o * n_pad);
}

// v_z = v_y ⊙ act'(z), global (n_pad / 16 * out).
__kernel void dense_grad_z(const uint n_pad, const int out, const int act,
                           __global const float* z,    // [out, n_pad]
                           __global const float* v_y,  // [out, n_pad]
                           __global float* v_z) {      // [out, n_pad] out
  const uint i = get_global_id(0);
  if (i * 16 >= n_pad * (uint)out) return;
  const float16 vy = vload16(i, v_y);
  vstore16(act ? vy * gelu16_grad(vload16(i, z)) : vy, i, v_z);
}

// v_x[i, g] = Σ_o v_z[o, g] W[o, i]; global (in, n_pad / 16).
__kernel void dense_backward_x(const uint n_pad, const int in, const int out,
                               __global const float* v_z,  // [out, n_pad]
                               __global const float* W,    // [out, in]
                               __global float* v_x) {      // [in, n_pad] out
  const int i = get_global_id(0);
  const uint blk = get_global_id(1);
  if (i >= in || blk * 16 >= n_pad) return;
  float16 acc = (float16)(0.f);
  for (int o = 0; o < out; ++o) acc = mad(vload16(blk, v_z + (size_t)o * n_pad), (float16)(W[(size_t)o * in + i]), acc);
  vstore16(acc, blk, v_x + (size_t)i * n_pad);
}

// partials[chunk, o, i] = Σ_{g in chunk} v_z[o, g] x[i, g], with i = in standing for the bias (x = 1).
// Register-blocked 4 outputs x 4 inputs per work-item (16 float16 accumulators), so each loaded lane
// vector feeds four multiply-adds. global (ceil((in + 1) / 4), ceil(out / 4), chunks); a chunk is
// chunk_blocks blocks of 16 Gaussians.
__kernel void dense_weight_partials(const uint n_pad, const int in, const int out, const uint chunk_blocks,
                                    __global const float* v_z,   // [out, n_pad]
                                    __global const float* x,     // [in, n_pad]
                                    __global float* partials) {  // [chunks, out, in + 1] out
  const int i0 = get_global_id(0) * 4;
  const int o0 = get_global_id(1) * 4;
  const uint chunk = get_global_id(2);
  if (i0 > in || o0 >= out) return;
  const uint blocks = n_pad / 16;
  const uint b0 = chunk * chunk_blocks, b1 = min(blocks, b0 + chunk_blocks);
  float16 acc[4][4];
  for (int b = 0; b < 4; ++b)
    for (int a = 0; a < 4; ++a) acc[b][a] = (float16)(0.f);
  for (uint blk = b0; blk < b1; ++blk) {
    float16 xv[4];
    for (int a = 0; a < 4; ++a) {
      const int i = i0 + a;
      xv[a] = i < in ? vload16(blk, x + (size_t)i * n_pad) : (float16)(i == in ? 1.f : 0.f);
    }
    for (int b = 0; b < 4; ++b) {
      const int o = min(o0 + b, out - 1);  // clamped rows are computed but never stored
      const float16 vz = vload16(blk, v_z + (size_t)o * n_pad);
      for (int a = 0; a < 4; ++a) acc[b][a] = mad(vz, xv[a], acc[b][a]);
    }
  }
  for (int b = 0; b < 4; ++b)
    for (int a = 0; a < 4; ++a)
      if (o0 + b < out && i0 + a <= in)
        partials[((size_t)chunk * out + o0 + b) * (in + 1) + i0 + a] = lane_sum16(acc[b][a]);
}

// v_W [out, in] and v_b [out] from the partials, chunks summed in order.
__kernel void dense_sum_partials(const int in, const int out, const uint chunks,
                                 __global const float* partials,  // [chunks, out, in + 1]
                                 __global float* v_W,             // [out, in] out
                                 __global float* v_b) {           // [out] out
  const uint j = get_global_id(0);
  const uint m = (uint)out * (uint)(in + 1);
  if (j >= m) return;
  const float s = sum_chunks_at(partials, m, chunks, j);
  const int o = j / (in + 1), i = j % (in + 1);
  if (i < in)
    v_W[(size_t)o * in + i] = s;
  else
    v_b[o] = s;
}
