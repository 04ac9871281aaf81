// Backward projection: sums each Gaussian's per-tile partials from rasterize_backward.cl and
// chains them through the conic inverse, the EWA projection, the covariance, the quaternion and
// the SH colour back to the stored parameters (means, raw quaternions, scales, opacities, colours).
// dL/dΣ₂ from dL/dconic: with M = Σ₂⁻¹ and G = [[v00, v01/2], [v01/2, v11]], dL/dΣ₂ = −M G M.
// Partners: raster/project_gaussians.cl (forward), common/gaussian_math.clh (the vjps),
// host/ops/raster/rasterizer.cpp, host/ref/raster/ (reference backward).
#include "common/camera.clh"
#include "common/gaussian_math.clh"
#include "raster/raster_defs.clh"

// Sums each Gaussian's per-tile partials (contiguous from gauss_offset) into one row. Kept apart
// from the chain rule below so that kernel is straight-line code the compiler can vectorise
// across work-items.
__kernel void sum_gaussian_partials(const uint n,
                                    __global const uint* tiles_touched,  // [n]
                                    __global const uint* gauss_offset,   // [n]
                                    __global const float* partials,      // [pairs, PARTIALS]
                                    __global float* summed) {            // [n, PARTIALS] out
  const uint g = get_global_id(0);
  if (g >= n) return;
  float acc[PARTIALS];
  for (int q = 0; q < PARTIALS; ++q) acc[q] = 0.f;
  const uint tiles = tiles_touched[g];
  __global const float* p = partials + (size_t)gauss_offset[g] * PARTIALS;
  for (uint t = 0; t < tiles; ++t)
    for (int q = 0; q < PARTIALS; ++q) acc[q] += p[(size_t)t * PARTIALS + q];
  for (int q = 0; q < PARTIALS; ++q) summed[(size_t)g * PARTIALS + q] = acc[q];
}

__kernel void project_gaussians_backward(const uint n,
                                         __global const float* cam,           // [HANDSPLAT_CAM_FLOATS]
                                         __global const float* means,         // [n, 3]
                                         __global const float* quats,         // [n, 4]
                                         __global const float* scales,        // [n, 3]
                                         __global const float* colors,        // [n, color floats]
                                         __global const float* conic,         // [n, 3]
                                         __global const uint* tiles_touched,  // [n]
                                         __global const float* summed,        // [n, PARTIALS]
                                         __global float* v_means,             // [n, 3] out
                                         __global float* v_quats,             // [n, 4] out
                                         __global float* v_scales,            // [n, 3] out
                                         __global float* v_opacities,         // [n] out
                                         __global float* v_colors) {          // [n, color floats] out
  const uint g = get_global_id(0);
  if (g >= n) return;
#if SH_DEGREE >= 0
  const int color_floats = (SH_DEGREE + 1) * (SH_DEGREE + 1) * 3;
#else
  const int color_floats = CHANNELS;
#endif
  if (tiles_touched[g] == 0u) {
    vstore3((float3)(0.f), g, v_means);
    vstore4((float4)(0.f), g, v_quats);
    vstore3((float3)(0.f), g, v_scales);
    v_opacities[g] = 0.f;
    for (int i = 0; i < color_floats; ++i) v_colors[(size_t)g * color_floats + i] = 0.f;
    return;
  }
  float acc[PARTIALS];
  for (int q = 0; q < PARTIALS; ++q) acc[q] = summed[(size_t)g * PARTIALS + q];

  const float3 mean = vload3(g, means);
  const float3 p = cam_transform(cam, mean);
  float3 v_mean = (float3)(0.f);
  float3 v_p = (float3)(0.f);

  // Colour.
#if SH_DEGREE >= 0
  {
    const float3 d_raw =
        mean - (float3)(cam[HANDSPLAT_CAM_POS + 0], cam[HANDSPLAT_CAM_POS + 1], cam[HANDSPLAT_CAM_POS + 2]);
    const float inv_len = rsqrt(fmax(dot(d_raw, d_raw), 1e-30f));
    const float3 dir = d_raw * inv_len;
    const int K = (SH_DEGREE + 1) * (SH_DEGREE + 1);
    float basis[16], v_basis[16];
    sh_basis(SH_DEGREE, dir, basis);
    __global const float* coef = colors + (size_t)g * color_floats;
    float v_ch[3];
    for (int c = 0; c < 3; ++c) {
      float value = 0.5f;
      for (int k = 0; k < K; ++k) value += basis[k] * coef[k * 3 + c];
      v_ch[c] = value < 0.f ? 0.f : acc[PARTIAL_COLOR + c];  // clamped channel: no gradient
    }
    for (int k = 0; k < K; ++k) {
      v_basis[k] = 0.f;
      for (int c = 0; c < 3; ++c) {
        v_colors[(size_t)g * color_floats + k * 3 + c] = basis[k] * v_ch[c];
        v_basis[k] += coef[k * 3 + c] * v_ch[c];
      }
    }
    const float3 v_dir = sh_basis_vjp(SH_DEGREE, dir, v_basis);
    v_mean += (v_dir - dir * dot(dir, v_dir)) * inv_len;
  }
#else
  for (int c = 0; c < CHANNELS; ++c) v_colors[(size_t)g * CHANNELS + c] = acc[PARTIAL_COLOR + c];
#endif
  v_opacities[g] = acc[PARTIAL_OPACITY];

  // Conic -> Σ₂.
  const float3 M = vload3(g, conic);  // (m00, m01, m11)
  const float G00 = acc[PARTIAL_CONIC + 0], G01 = 0.5f * acc[PARTIAL_CONIC + 1], G11 = acc[PARTIAL_CONIC + 2];
  // MG = M·G, then V = −MG·M.
  const float a00 = M.x * G00 + M.y * G01, a01 = M.x * G01 + M.y * G11;
  const float a10 = M.y * G00 + M.z * G01, a11 = M.y * G01 + M.z * G11;
  const float3 v_cov2 = (float3)(-(a00 * M.x + a01 * M.y), -(a00 * M.y + a01 * M.z), -(a10 * M.y + a11 * M.z));

  // Centre u = fx x/z + cx, v = fy y/z + cy; depth output is z itself.
  const float fx = cam[HANDSPLAT_CAM_FX], fy = cam[HANDSPLAT_CAM_FY];
  const float rz = 1.f / p.z;
  const float vu = acc[PARTIAL_U], vv = acc[PARTIAL_V];
  v_p += (float3)(vu * fx * rz, vv * fy * rz, -(vu * fx * p.x + vv * fy * p.y) * rz * rz + acc[PARTIAL_DEPTH]);

  float R[9], Mm[9], Sigma[9], W[9], T[6], vSigma[9], vR[9];
  const float4 q = vload4(g, quats);
  const float3 s = vload3(g, scales);
  quat_to_rotmat(q, R);
  covariance3d(R, s, Mm, Sigma);
  for (int i = 0; i < 9; ++i) W[i] = cam[HANDSPLAT_CAM_R + i];
  project_covariance(p, W, Sigma, fx, fy, cam[HANDSPLAT_CAM_LIM_X], cam[HANDSPLAT_CAM_LIM_Y], T);
  project_covariance_vjp(p, W, Sigma, fx, fy, cam[HANDSPLAT_CAM_LIM_X], cam[HANDSPLAT_CAM_LIM_Y], T, v_cov2, vSigma,
                         &v_p);
  float3 v_s;
  covariance3d_vjp(R, s, Mm, vSigma, vR, &v_s);
  vstore4(quat_to_rotmat_vjp(q, vR), g, v_quats);
  vstore3(v_s, g, v_scales);
  // p = W mean + t.
  v_mean += (float3)(W[0] * v_p.x + W[3] * v_p.y + W[6] * v_p.z, W[1] * v_p.x + W[4] * v_p.y + W[7] * v_p.z,
                     W[2] * v_p.x + W[5] * v_p.y + W[8] * v_p.z);
  vstore3(v_mean, g, v_means);
}
