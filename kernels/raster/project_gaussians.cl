// Steps 1-4 of the render contract per Gaussian: camera-space centre, projected conic and centre,
// conservative pixel box and its tile rectangle, colour (SH evaluated), and the depth sort key.
// Partners: host/ops/raster/rasterizer.cpp (wrapper), host/ref/raster/ (reference),
// raster/project_gaussians_backward.cl (vjp), tests/ops/test_raster_*.cpp.
#include "common/camera.clh"
#include "common/gaussian_math.clh"
#include "raster/raster_defs.clh"

inline int all_finite(__global const float* p, const int k) {
  int ok = 1;
  for (int i = 0; i < k; ++i) ok &= isfinite(p[i]);
  return ok;
}

__kernel void project_gaussians(const uint n, const int width, const int height,
                                __global const float* cam,        // [HANDSPLAT_CAM_FLOATS]
                                __global const float* means,      // [n, 3]
                                __global const float* quats,      // [n, 4] (w, x, y, z), any norm > 0
                                __global const float* scales,     // [n, 3]
                                __global const float* opacities,  // [n]
                                __global const float* colors,     // [n, (SH_DEGREE+1)² * 3] or [n, CHANNELS]
                                __global float* xy,               // [n, 2] out: centre (u, v)
                                __global float* conic,            // [n, 3] out: Σ₂⁻¹ (00, 01, 11)
                                __global float* depth,            // [n] out: camera-space z
                                __global float* radius,           // [n, 2] out: box half-widths (x, y)
                                __global float* rgb,              // [n, CHANNELS] out: colour
                                __global int* tile_rect,          // [n, 4] out: tiles [x0, x1) x [y0, y1)
                                __global uint* tiles_touched,     // [n] out: tile count, 0 when culled
                                __global uint* depth_key,         // [n] out: sort key, ascending z
                                __global uint* bad_inputs) {      // [1] counter of non-finite Gaussians
  const uint g = get_global_id(0);
  if (g >= n) return;
  tiles_touched[g] = 0u;
  depth_key[g] = 0xffffffffu;
  tile_rect[g * 4 + 0] = tile_rect[g * 4 + 1] = tile_rect[g * 4 + 2] = tile_rect[g * 4 + 3] = 0;

#if SH_DEGREE >= 0
  const int color_floats = (SH_DEGREE + 1) * (SH_DEGREE + 1) * 3;
#else
  const int color_floats = CHANNELS;
#endif
  const float4 q = vload4(g, quats);
  if (!all_finite(means + g * 3, 3) || !all_finite(quats + g * 4, 4) || !all_finite(scales + g * 3, 3) ||
      !isfinite(opacities[g]) || !all_finite(colors + (size_t)g * color_floats, color_floats) || dot(q, q) == 0.f) {
    atomic_inc(bad_inputs);
    return;
  }
  const float3 mean = vload3(g, means);
  const float3 p = cam_transform(cam, mean);
  const float o = opacities[g];
  if (p.z < cam[HANDSPLAT_CAM_NEAR] || o < HANDSPLAT_ALPHA_MIN) return;

  float R[9], M[9], Sigma[9], W[9], T[6];
  quat_to_rotmat(q, R);
  covariance3d(R, vload3(g, scales), M, Sigma);
  for (int i = 0; i < 9; ++i) W[i] = cam[HANDSPLAT_CAM_R + i];
  const float fx = cam[HANDSPLAT_CAM_FX], fy = cam[HANDSPLAT_CAM_FY];
  const float3 cov2 = project_covariance(p, W, Sigma, fx, fy, cam[HANDSPLAT_CAM_LIM_X], cam[HANDSPLAT_CAM_LIM_Y], T);
  const float det = cov2.x * cov2.z - cov2.y * cov2.y;
  if (!(det > 0.f)) return;
  const float u = fx * p.x / p.z + cam[HANDSPLAT_CAM_CX];
  const float v = fy * p.y / p.z + cam[HANDSPLAT_CAM_CY];

  // Conservative box (contract step 4), padded a hair so float rounding cannot drop a pixel whose
  // α rounds up to 1/255.
  const float extent = 2.f * log(HANDSPLAT_ALPHA_LEVELS * o);
  const float hw = sqrt(extent * cov2.x) * 1.0001f + 1e-4f;
  const float hh = sqrt(extent * cov2.z) * 1.0001f + 1e-4f;
  // Pixel i is inside when |i + 0.5 - u| <= hw; clamp in float first so huge boxes cannot overflow int.
  const float fx0 = fmax(ceil(u - hw - 0.5f), 0.f), fx1 = fmin(floor(u + hw - 0.5f), (float)(width - 1));
  const float fy0 = fmax(ceil(v - hh - 0.5f), 0.f), fy1 = fmin(floor(v + hh - 0.5f), (float)(height - 1));
  if (!(fx0 <= fx1 && fy0 <= fy1)) return;
  const int tx0 = (int)fx0 / TILE_W, tx1 = (int)fx1 / TILE_W + 1;
  const int ty0 = (int)fy0 / TILE_H, ty1 = (int)fy1 / TILE_H + 1;

  const float inv_det = 1.f / det;
  vstore2((float2)(u, v), g, xy);
  vstore3((float3)(cov2.z * inv_det, -cov2.y * inv_det, cov2.x * inv_det), g, conic);
  depth[g] = p.z;
  vstore2((float2)(hw, hh), g, radius);
  vstore4((int4)(tx0, tx1, ty0, ty1), g, tile_rect);
  tiles_touched[g] = (uint)((tx1 - tx0) * (ty1 - ty0));
  depth_key[g] = as_uint(p.z);  // z > 0, so IEEE bits order like the values

#if SH_DEGREE >= 0
  float3 dir = mean - (float3)(cam[HANDSPLAT_CAM_POS + 0], cam[HANDSPLAT_CAM_POS + 1], cam[HANDSPLAT_CAM_POS + 2]);
  dir *= rsqrt(fmax(dot(dir, dir), 1e-30f));
  float basis[16];
  sh_basis(SH_DEGREE, dir, basis);
  __global const float* coef = colors + (size_t)g * color_floats;
  for (int c = 0; c < 3; ++c) {
    float acc = 0.5f;
    for (int k = 0; k < (SH_DEGREE + 1) * (SH_DEGREE + 1); ++k) acc += basis[k] * coef[k * 3 + c];
    rgb[g * 3 + c] = fmax(acc, 0.f);
  }
#else
  for (int c = 0; c < CHANNELS; ++c) rgb[(size_t)g * CHANNELS + c] = colors[(size_t)g * CHANNELS + c];
#endif
}
