// How far a float kernel may sit from its double-precision reference in host/ref/, one named
// constant per comparison, with the reason. Shared by the kernel tests (tests/ops/) and
// `handsplat selftest` (host/selftest/), so the check a user runs on a new device is exactly as
// strict as the one CI runs: change a bound here and both move.
#pragma once

namespace handsplat::ref::tol {

// Elementwise |got − want| <= atol + rtol·|want|.
struct Elementwise {
  double atol, rtol;
};
// |got − want| <= atol_rel·max|want| + rtol·|want|, max over the compared buffer: for gradients,
// whose rounding is relative to the largest entry rather than to each one.
struct ScaledToMax {
  double atol_rel, rtol;
};

// Rasterizer forward (colour, alpha, depth away from threshold pixels): float32 compositing of up
// to ~100 Gaussians per pixel rounds at ~6e-8 relative per step, so the accumulated error stays
// below 1e-5 for values of order 1; depth (metres, up to ~6) is compared relatively.
inline constexpr Elementwise kRasterImage{1e-5, 1e-5};
// Rasterizer backward (dL/d every Gaussian field for L = Σ W·image).
inline constexpr ScaledToMax kRasterGrad{1e-5, 1e-4};

// Masked SSIM: float32 window sums of ~121 terms, then ratios of small variances (C2 = 9e-4): the
// map carries ~1e-5 relative error, the mean over the mask far less. Gradient entries are
// O(1/(C·Σm)); rounding is relative to the largest entry.
inline constexpr double kSsimValueAtol = 2e-5;
inline constexpr ScaledToMax kSsimGrad{2e-4, 2e-3};

// Mask loss: float per-element terms, sums folded in double.
inline constexpr Elementwise kMaskValue{1e-7, 1e-5};
inline constexpr double kMaskGradAtol = 1e-6;

// LPIPS: float through up to 13 convolutions and unit normalisation, relative to the O(1e-1) loss.
inline constexpr Elementwise kLpipsValue{1e-7, 2e-4};
inline constexpr ScaledToMax kLpipsGrad{2e-3, 1e-2};

// Posing by linear blend skinning (kernels/agent/pose.cl): a handful of float products per output.
inline constexpr Elementwise kPoseMeans{1e-6, 1e-5};
inline constexpr Elementwise kPoseQuats{1e-6, 1e-5};
inline constexpr Elementwise kPoseScales{1e-9, 1e-6};
inline constexpr Elementwise kPoseGrad{1e-5, 1e-5};       // v_x, v_q, v_w
inline constexpr Elementwise kPoseScaleGrad{1e-6, 1e-6};  // v_scales
// Per-joint gradients sum n Gaussians' terms: absolute part kPoseJointGradAtolPerRootN·√n.
inline constexpr double kPoseJointGradAtolPerRootN = 1e-5;
inline constexpr double kPoseJointGradRtol = 1e-5;

// Adam after a few steps: the update is lr·m̂/(√v̂ + ε), O(lr) per step in float, so the bound is
// absolute and scales with the learning rate (1.6e-4 and 1e-2 in the tests).
inline constexpr double kAdamAtolSmallLr = 1e-6;  // lr 1.6e-4
inline constexpr double kAdamAtolLargeLr = 1e-5;  // lr 1e-2

}  // namespace handsplat::ref::tol
