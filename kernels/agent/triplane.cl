// Triplane sampling (forward gather) and its vjp: position gradients per Gaussian, and plane gradients
// by a deterministic scatter: each Gaussian emits 12 (texel, weight) pairs, the host radix-sorts them by
// texel, and one work-item per (texel, channel) sums its run in sorted (= Gaussian) order. No atomics.
// Conventions (align_corners, planes [3, R, R, C], xy/xz/yz) as host/ref/agent/agent_ref.cpp.
// Partners: host/ops/agent/agent_ops.cpp (wrapper), tests/ops/test_agent_kernels.cpp.

// Base texel, fraction and dp/dx (0 where clamped) along one axis.
inline float axis_sample(const float x, const float lo, const float scale, const int R, int* i0, float* dpdx) {
  const float p_raw = (x - lo) * scale;
  const float p = clamp(p_raw, 0.f, (float)(R - 1));
  *i0 = min((int)floor(p), R - 2);
  *dpdx = (p_raw > 0.f && p_raw < (float)(R - 1)) ? scale : 0.f;
  return p - (float)(*i0);
}

inline void plane_axes(const int p, int* a, int* b) {
  *a = p == 2 ? 1 : 0;
  *b = p == 0 ? 1 : 2;
}

__kernel void triplane_sample(const uint n, const uint n_pad, const int R, const int C,
                              __global const float* box,     // [6]: lo xyz, (R-1)/(hi-lo) xyz
                              __global const float* planes,  // [3, R, R, C]
                              __global const float* points,  // [n, 3]
                              __global float* feats) {       // [3C, n_pad] out, pad lanes 0
  const uint g = get_global_id(0);
  if (g >= n_pad) return;
  if (g >= n) {
    for (int f = 0; f < 3 * C; ++f) feats[(size_t)f * n_pad + g] = 0.f;
    return;
  }
  for (int p = 0; p < 3; ++p) {
    int a, b, ia, ib;
    float da, db;
    plane_axes(p, &a, &b);
    const float fa = axis_sample(points[g * 3 + a], box[a], box[3 + a], R, &ia, &da);
    const float fb = axis_sample(points[g * 3 + b], box[b], box[3 + b], R, &ib, &db);
    __global const float* t00 = planes + ((size_t)p * R * R + (size_t)ib * R + ia) * C;
    __global const float* t10 = t00 + C;
    __global const float* t01 = t00 + (size_t)R * C;
    __global const float* t11 = t01 + C;
    const float w00 = (1.f - fa) * (1.f - fb), w10 = fa * (1.f - fb), w01 = (1.f - fa) * fb, w11 = fa * fb;
    for (int c = 0; c < C; ++c)
      feats[(size_t)(p * C + c) * n_pad + g] = w00 * t00[c] + w10 * t10[c] + w01 * t01[c] + w11 * t11[c];
  }
}

// Per Gaussian: dL/dpoints, and the 12 (texel key, weight) pairs of its bilinear footprints.
__kernel void triplane_backward_points(const uint n, const uint n_pad, const int R, const int C,
                                       __global const float* box,      // [6]
                                       __global const float* planes,   // [3, R, R, C]
                                       __global const float* points,   // [n, 3]
                                       __global const float* v_feats,  // [3C, n_pad]
                                       __global float* v_points,       // [n, 3] out
                                       __global uint* keys,            // [n * 12] out: texel in [0, 3R²)
                                       __global uint* vals,            // [n * 12] out: pair index
                                       __global float* weights) {      // [n * 12] out: bilinear weight
  const uint g = get_global_id(0);
  if (g >= n) return;
  float vp[3] = {0.f, 0.f, 0.f};
  for (int p = 0; p < 3; ++p) {
    int a, b, ia, ib;
    float da, db;
    plane_axes(p, &a, &b);
    const float fa = axis_sample(points[g * 3 + a], box[a], box[3 + a], R, &ia, &da);
    const float fb = axis_sample(points[g * 3 + b], box[b], box[3 + b], R, &ib, &db);
    const uint t00 = (uint)(p * R * R + ib * R + ia);
    const uint tex[4] = {t00, t00 + 1u, t00 + (uint)R, t00 + (uint)R + 1u};
    const float w[4] = {(1.f - fa) * (1.f - fb), fa * (1.f - fb), (1.f - fa) * fb, fa * fb};
    const float dwa[4] = {-(1.f - fb), 1.f - fb, -fb, fb};
    const float dwb[4] = {-(1.f - fa), -fa, 1.f - fa, fa};
    float ga = 0.f, gb = 0.f;
    for (int k = 0; k < 4; ++k) {
      __global const float* t = planes + (size_t)tex[k] * C;
      float d = 0.f;
      for (int c = 0; c < C; ++c) d += t[c] * v_feats[(size_t)(p * C + c) * n_pad + g];
      ga += dwa[k] * d;
      gb += dwb[k] * d;
      const uint pair = g * 12u + (uint)(p * 4 + k);
      keys[pair] = tex[k];
      vals[pair] = pair;
      weights[pair] = w[k];
    }
    vp[a] += ga * da;
    vp[b] += gb * db;
  }
  for (int c = 0; c < 3; ++c) v_points[g * 3 + c] = vp[c];
}

// ranges [texels, 2] must be zero beforehand; runs of equal sorted keys get [start, end).
__kernel void texel_ranges(const uint pairs,
                           __global const uint* sorted_keys,  // [pairs]
                           __global uint* ranges) {           // [texels, 2]
  const uint i = get_global_id(0);
  if (i >= pairs) return;
  const uint k = sorted_keys[i];
  if (i == 0 || sorted_keys[i - 1] != k) ranges[k * 2 + 0] = i;
  if (i + 1 == pairs || sorted_keys[i + 1] != k) ranges[k * 2 + 1] = i + 1;
}

// v_planes[t, c] = Σ over the run of texel t of weight · v_feats[plane(t) C + c, Gaussian].
__kernel void triplane_gather(const uint texels, const uint n_pad, const int R, const int C,
                              __global const uint* ranges,       // [texels, 2]
                              __global const uint* sorted_vals,  // [pairs]
                              __global const float* weights,     // [pairs] (unsorted, indexed by pair)
                              __global const float* v_feats,     // [3C, n_pad]
                              __global float* v_planes) {        // [3, R, R, C] out
  const uint c = get_global_id(0);
  const uint t = get_global_id(1);
  if (c >= (uint)C || t >= texels) return;
  const uint p = t / (uint)(R * R);
  __global const float* vf = v_feats + (size_t)(p * C + c) * n_pad;
  const uint start = ranges[t * 2 + 0], end = ranges[t * 2 + 1];
  float s = 0.f;
  for (uint i = start; i < end; ++i) {
    const uint pair = sorted_vals[i];
    s += weights[pair] * vf[pair / 12u];
  }
  v_planes[(size_t)t * C + c] = s;
}
