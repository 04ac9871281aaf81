/* The render contract's constants and the camera block's layout, read by the kernels (embedded with
   them and included as "handsplat/render_contract.h") and by the host: the wrapper that writes the
   block (host/ops/raster/rasterizer.cpp), the double references (host/ref/raster/) and the test
   scenes' threshold checks. Plain C preprocessor only, so OpenCL C 1.2 and C++ read the same lines.
   Partners: kernels/common/camera.clh, kernels/raster/raster_defs.clh, docs/rasterizer.md. */
#ifndef HANDSPLAT_RENDER_CONTRACT_H
#define HANDSPLAT_RENDER_CONTRACT_H

/* A contract constant as the language's working float type: single in the kernels (where a bare
   double literal needs cl_khr_fp64, and where the device has it would silently compute in double),
   double on the host, so each side keeps the value it always compared against (1.0f / 255.0f there,
   1.0 / 255.0 here). Either macro marks OpenCL C: clang sets __OPENCL_C_VERSION__ (not
   __OPENCL_VERSION__) at -cl-std=CL1.2. The typedef fails the kernel build should a constant ever
   come out double. */
#if defined(__OPENCL_C_VERSION__) || defined(__OPENCL_VERSION__)
#define HANDSPLAT_REAL(x) x##f
typedef char handsplat_contract_is_single[sizeof(HANDSPLAT_REAL(1.0)) == sizeof(float) ? 1 : -1];
#else
#define HANDSPLAT_REAL(x) x
#endif

/* Steps 4 and 6: α below one 8-bit level is skipped, so a Gaussian with o < 1/255 is culled and its
   pixel box ends where o·exp(power) falls to 1/255 (half-widths sqrt(2 ln(255 o) Σ₂₀₀), ...₁₁). */
#define HANDSPLAT_ALPHA_LEVELS HANDSPLAT_REAL(255.0)
#define HANDSPLAT_ALPHA_MIN (HANDSPLAT_REAL(1.0) / HANDSPLAT_ALPHA_LEVELS)
/* Step 6: α is capped below 1 so that 1 − α stays >= 0.01 and the backward pass can divide by it. */
#define HANDSPLAT_ALPHA_MAX HANDSPLAT_REAL(0.99)
/* Step 6: a pixel stops before the Gaussian that would take its transmittance below this. */
#define HANDSPLAT_T_MIN HANDSPLAT_REAL(1e-4)
/* Step 2: the projection Jacobian takes x/z clamped to ±1.3·W/(2 fx) (y/z likewise), 1.3 times the
   image's half-extent, so a Gaussian far outside the frustum does not blow up its 2D covariance. */
#define HANDSPLAT_FRUSTUM_CLAMP HANDSPLAT_REAL(1.3)
/* Step 2: added to the diagonal of Σ₂ (pixels²), the 3DGS low-pass: every Gaussian covers about a
   pixel at least, and Σ₂ stays invertible. */
#define HANDSPLAT_COV2D_BLUR HANDSPLAT_REAL(0.3)

/* The camera block: HANDSPLAT_CAM_FLOATS floats uploaded per render, offsets of each field. */
#define HANDSPLAT_CAM_R 0    /* [9] world-to-camera rotation, row-major */
#define HANDSPLAT_CAM_T 9    /* [3] world-to-camera translation */
#define HANDSPLAT_CAM_POS 12 /* [3] camera centre in world space (origin of SH view directions) */
#define HANDSPLAT_CAM_FX 15  /* focal lengths and principal point, pixels */
#define HANDSPLAT_CAM_FY 16
#define HANDSPLAT_CAM_CX 17
#define HANDSPLAT_CAM_CY 18
#define HANDSPLAT_CAM_NEAR 19  /* near plane: Gaussians with camera z below it are culled */
#define HANDSPLAT_CAM_LIM_X 20 /* HANDSPLAT_FRUSTUM_CLAMP · W / (2 fx): bound of |x/z| in the Jacobian */
#define HANDSPLAT_CAM_LIM_Y 21 /* HANDSPLAT_FRUSTUM_CLAMP · H / (2 fy) */
#define HANDSPLAT_CAM_FLOATS 22

/* Each field starts where the one before it ends, so a field added or resized without moving the
   rest fails the build on both sides. */
#if HANDSPLAT_CAM_T != HANDSPLAT_CAM_R + 9 || HANDSPLAT_CAM_POS != HANDSPLAT_CAM_T + 3 ||          \
    HANDSPLAT_CAM_FX != HANDSPLAT_CAM_POS + 3 || HANDSPLAT_CAM_FY != HANDSPLAT_CAM_FX + 1 ||       \
    HANDSPLAT_CAM_CX != HANDSPLAT_CAM_FY + 1 || HANDSPLAT_CAM_CY != HANDSPLAT_CAM_CX + 1 ||        \
    HANDSPLAT_CAM_NEAR != HANDSPLAT_CAM_CY + 1 || HANDSPLAT_CAM_LIM_X != HANDSPLAT_CAM_NEAR + 1 || \
    HANDSPLAT_CAM_LIM_Y != HANDSPLAT_CAM_LIM_X + 1 || HANDSPLAT_CAM_FLOATS != HANDSPLAT_CAM_LIM_Y + 1
#error "render_contract.h: the camera block's fields overlap or leave a gap"
#endif

#endif
