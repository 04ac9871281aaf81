// Output heads of the agent decoders: feature-major raw MLP outputs [F, n_pad] to per-Gaussian rows, with
// their vjps (which write zeros into the pad lanes, as the dense backward expects). Colour = sigmoid(raw),
// LBS weights = softmax((prior + raw) / τ). Maths as host/ref/agent/agent_ref.cpp. Partners:
// host/ops/agent/agent_ops.cpp (Heads), tests/ops/test_agent_kernels.cpp.

__kernel void head_sigmoid(const uint n, const uint n_pad, const int F,
                           __global const float* raw,  // [F, n_pad]
                           __global float* out) {      // [n, F]
  const uint g = get_global_id(0);
  if (g >= n) return;
  for (int f = 0; f < F; ++f) out[(size_t)g * F + f] = 1.f / (1.f + exp(-raw[(size_t)f * n_pad + g]));
}

__kernel void head_sigmoid_backward(const uint n, const uint n_pad, const int F,
                                    __global const float* raw,    // [F, n_pad]
                                    __global const float* v_out,  // [n, F]
                                    __global float* v_raw) {      // [F, n_pad] out
  const uint g = get_global_id(0);
  if (g >= n_pad) return;
  for (int f = 0; f < F; ++f) {
    float v = 0.f;
    if (g < n) {
      const float s = 1.f / (1.f + exp(-raw[(size_t)f * n_pad + g]));
      v = v_out[(size_t)g * F + f] * s * (1.f - s);
    }
    v_raw[(size_t)f * n_pad + g] = v;
  }
}

#define MAX_K 64

__kernel void head_softmax(const uint n, const uint n_pad, const int K, const float inv_tau,
                           __global const float* raw,    // [K, n_pad]
                           __global const float* prior,  // [n, K]
                           __global float* out) {        // [n, K]
  const uint g = get_global_id(0);
  if (g >= n) return;
  float z[MAX_K];
  float m = -INFINITY;
  for (int k = 0; k < K; ++k) {
    z[k] = (prior[(size_t)g * K + k] + raw[(size_t)k * n_pad + g]) * inv_tau;
    m = fmax(m, z[k]);
  }
  float s = 0.f;
  for (int k = 0; k < K; ++k) s += z[k] = exp(z[k] - m);
  for (int k = 0; k < K; ++k) out[(size_t)g * K + k] = z[k] / s;
}

// v_raw = w ⊙ (v − Σ w v) / τ with w recomputed.
__kernel void head_softmax_backward(const uint n, const uint n_pad, const int K, const float inv_tau,
                                    __global const float* raw,    // [K, n_pad]
                                    __global const float* prior,  // [n, K]
                                    __global const float* v_out,  // [n, K]
                                    __global float* v_raw) {      // [K, n_pad] out
  const uint g = get_global_id(0);
  if (g >= n_pad) return;
  if (g >= n) {
    for (int k = 0; k < K; ++k) v_raw[(size_t)k * n_pad + g] = 0.f;
    return;
  }
  float z[MAX_K];
  float m = -INFINITY;
  for (int k = 0; k < K; ++k) {
    z[k] = (prior[(size_t)g * K + k] + raw[(size_t)k * n_pad + g]) * inv_tau;
    m = fmax(m, z[k]);
  }
  float s = 0.f;
  for (int k = 0; k < K; ++k) s += z[k] = exp(z[k] - m);
  float d = 0.f;
  for (int k = 0; k < K; ++k) d += (z[k] /= s) * v_out[(size_t)g * K + k];
  for (int k = 0; k < K; ++k) v_raw[(size_t)k * n_pad + g] = z[k] * (v_out[(size_t)g * K + k] - d) * inv_tau;
}

// Geometry head (paper mode): raw [10] = (δq 4, δs 3, δx 3) gives the canonical Gaussian
// q = q0 + δq (the rasterizer normalises), s = s0 · exp(δs), x = μ + δx.
__kernel void head_geometry(const uint n, const uint n_pad,
                            __global const float* raw,  // [10, n_pad]
                            __global const float* mu,   // [n, 3]
                            __global const float* q0,   // [n, 4]
                            __global const float* s0,   // [n, 3]
                            __global float* x,          // [n, 3] out
                            __global float* q,          // [n, 4] out
                            __global float* s) {        // [n, 3] out
  const uint g = get_global_id(0);
  if (g >= n) return;
  for (int c = 0; c < 4; ++c) q[g * 4 + c] = q0[g * 4 + c] + raw[(size_t)c * n_pad + g];
  for (int c = 0; c < 3; ++c) {
    s[g * 3 + c] = s0[g * 3 + c] * exp(raw[(size_t)(4 + c) * n_pad + g]);
    x[g * 3 + c] = mu[g * 3 + c] + raw[(size_t)(7 + c) * n_pad + g];
  }
}

__kernel void head_geometry_backward(const uint n, const uint n_pad,
                                     __global const float* raw,  // [10, n_pad]
                                     __global const float* s0,   // [n, 3]
                                     __global const float* v_x,  // [n, 3]
                                     __global const float* v_q,  // [n, 4]
                                     __global const float* v_s,  // [n, 3]
                                     __global float* v_raw) {    // [10, n_pad] out
  const uint g = get_global_id(0);
  if (g >= n_pad) return;
  const int live = g < n;
  for (int c = 0; c < 4; ++c) v_raw[(size_t)c * n_pad + g] = live ? v_q[g * 4 + c] : 0.f;
  for (int c = 0; c < 3; ++c) {
    v_raw[(size_t)(4 + c) * n_pad + g] =
        live ? v_s[g * 3 + c] * s0[g * 3 + c] * exp(raw[(size_t)(4 + c) * n_pad + g]) : 0.f;
    v_raw[(size_t)(7 + c) * n_pad + g] = live ? v_x[g * 3 + c] : 0.f;
  }
}

// Explicit per-Gaussian scale and opacity (the object's 3DGS parameters, docs/training.md "Explicit
// Gaussians and densification"): one log scale ℓ per Gaussian multiplies all three axes, so the
// initial disc keeps its shape (isotropic in the released code's sense), s = s0 · exp(ℓ), and
// opacity = sigmoid(logit). Rows, not feature-major: these are parameters, not MLP outputs.
__kernel void head_explicit(const uint n,
                            __global const float* s0,     // [n, 3]
                            __global const float* ls,     // [n]
                            __global const float* logit,  // [n]
                            __global float* s,            // [n, 3] out
                            __global float* o) {          // [n] out
  const uint g = get_global_id(0);
  if (g >= n) return;
  const float e = exp(ls[g]);
  for (int c = 0; c < 3; ++c) s[g * 3 + c] = s0[g * 3 + c] * e;
  o[g] = 1.f / (1.f + exp(-logit[g]));
}

// dL/dℓ = Σ_c dL/ds_c · s_c (ds_c/dℓ = s_c); dL/dlogit = dL/do · o (1 − o).
__kernel void head_explicit_backward(const uint n,
                                     __global const float* s0,     // [n, 3]
                                     __global const float* ls,     // [n]
                                     __global const float* logit,  // [n]
                                     __global const float* v_s,    // [n, 3]
                                     __global const float* v_o,    // [n]
                                     __global float* v_ls,         // [n] out
                                     __global float* v_logit) {    // [n] out
  const uint g = get_global_id(0);
  if (g >= n) return;
  const float e = exp(ls[g]);
  float acc = 0.f;
  for (int c = 0; c < 3; ++c) acc += v_s[g * 3 + c] * s0[g * 3 + c] * e;
  v_ls[g] = acc;
  const float o = 1.f / (1.f + exp(-logit[g]));
  v_logit[g] = v_o[g] * o * (1.f - o);
}
