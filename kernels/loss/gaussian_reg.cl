// Per-Gaussian regularisers of seed paper eq. 7. L_color = mean_{i,k} |c_ik − c̄_k| with c̄ the
// agent's mean colour (differentiated too): pass 1 sums each channel per chunk of Gaussians, pass 2
// sums |d| and sign(d) per chunk, the host folds the chunks in double (deterministic, no atomics),
// and color_grad adds λ/(nC) · (sign(d_ik) − mean_i sign(d_ik)). L_scale = mean s² goes through
// kernels/optim/reduce.cl and util/axpy.cl. Partners: host/ops/loss/gaussian_reg.cpp,
// host/ref/loss/losses.cpp (reference), tests/ops/test_loss_reg.cpp.
#include "common/defs.clh"

// global (chunks, C): partials[chunk, k] = Σ_{i in chunk} colors[i, k].
__kernel void color_channel_sums(const uint n, const uint channels, const uint chunk,
                                 __global const float* colors,  // [n, C]
                                 __global float* partials) {    // [chunks, C]
  const uint ch = get_global_id(0), k = get_global_id(1);
  if (ch * chunk >= n || k >= channels) return;
  const uint end = min(n, (ch + 1u) * chunk);
  float s = 0.0f;
  for (uint i = ch * chunk; i < end; ++i) s += colors[(size_t)i * channels + k];
  partials[ch * channels + k] = s;
}

// global (chunks, C): partials[chunk, k, 0..1] = Σ |c − c̄|, Σ sign(c − c̄).
__kernel void color_abs_sums(const uint n, const uint channels, const uint chunk,
                             __global const float* colors,  // [n, C]
                             __global const float* mean,    // [C]
                             __global float* partials) {    // [chunks, C, 2]
  const uint ch = get_global_id(0), k = get_global_id(1);
  if (ch * chunk >= n || k >= channels) return;
  const uint end = min(n, (ch + 1u) * chunk);
  const float mk = mean[k];
  float a = 0.0f, s = 0.0f;
  for (uint i = ch * chunk; i < end; ++i) {
    const float d = colors[(size_t)i * channels + k] - mk;
    a += fabs(d);
    s += sign(d);
  }
  partials[(ch * channels + k) * 2u] = a;
  partials[(ch * channels + k) * 2u + 1u] = s;
}

// grad[i, k] += scale · (sign(c_ik − c̄_k) − mean_sign[k]), scale = λ / (nC).
__kernel void color_grad(const uint n, const uint channels, const float scale,
                         __global const float* colors,     // [n, C]
                         __global const float* mean,       // [C]
                         __global const float* mean_sign,  // [C]
                         __global float* grad) {           // [n, C] accumulated
  const uint e = get_global_id(0);
  if (e >= n * channels) return;
  const uint k = e % channels;
  grad[e] += scale * (sign(colors[e] - mean[k]) - mean_sign[k]);
}
