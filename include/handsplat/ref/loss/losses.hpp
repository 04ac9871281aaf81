// Double-precision references of the training losses (seed paper eq. 4-7): masked SSIM, the mask
// loss, L_LBS, L_color and L_scale, each returning its value and its gradient. Direct (non-separable)
// formulas, independent of the kernels. Partners: kernels/loss/*.cl, host/ops/loss/, tests/ref/test_loss_*.cpp.
#pragma once

#include <vector>

namespace handsplat::ref {

struct LossGrad {
  double value = 0.0;
  std::vector<double> grad;  // d value / d input, same layout as the input
};

// Normalised 1-D Gaussian window of `size` taps (odd), sigma as given; the 2-D window is its outer product.
std::vector<double> gaussian_window(int size = 11, double sigma = 1.5);

// 1 − (Σ_p m(p) · mean_c SSIM_c(p)) / Σ_p m(p) over planar [C, H, W] images and an [H, W] mask;
// local statistics from the 11x11 window with zero padding (conv2d, padding = 5). Empty mask: 0, 0.
LossGrad ssim_loss(const std::vector<double>& pred, const std::vector<double>& gt, const std::vector<double>& mask,
                   int channels, int height, int width, double c1 = 1e-4, double c2 = 9e-4);

struct MaskLossD {
  double in_mask = 0.0, background = 0.0;  // unweighted terms
  double total = 0.0;                      // w_in * in_mask + w_bg * background
  std::vector<double> grad;                // d total / d pred, [C, H, W]
};
// in_mask = n_in Σ_{c,p} m(p)·|pred − gt| (l2: (pred − gt)²); background = n_bg Σ_{c,p} (1 − u(p))·|pred − b_c|.
// n_in, n_bg <= 0 mean 1/(C·H·W); background colour b (empty: black; channels past its end take its last).
MaskLossD mask_loss(const std::vector<double>& pred, const std::vector<double>& gt, const std::vector<double>& mask,
                    const std::vector<double>& union_mask, int channels, int height, int width, bool l2, double w_in,
                    double w_bg, double n_in = 0.0, double n_bg = 0.0, const std::vector<double>& background = {});
// m·x + (1 − m)·b per channel, [C, H, W] from [C, H, W] and an [H, W] mask (b as in mask_loss).
std::vector<double> mask_composite(const std::vector<double>& x, const std::vector<double>& mask, int channels,
                                   const std::vector<double>& background);

// image[:, y0 : y0 + size, x0 : x0 + size] of a [C, H, W] image, [C, size, size]; and its adjoint, v_image
// (sized [C, H, W]) += v_patch at the window. Both throw std::invalid_argument when the window leaves the image.
std::vector<double> image_patch(const std::vector<double>& image, int channels, int height, int width, int x0, int y0,
                                int size);
void image_patch_add(const std::vector<double>& v_patch, int channels, int height, int width, int x0, int y0, int size,
                     std::vector<double>& v_image);

// Mean over n·16 of (w − t)²; grad with respect to w.
LossGrad lbs_loss(const std::vector<double>& weights, const std::vector<double>& targets);

// Mean over n·C of |c_i,k − mean_j c_j,k| (the mean is differentiated too); colors [n, C].
LossGrad color_loss(const std::vector<double>& colors, int channels);
// Mean over the n·3 entries of s²; scales [n, 3].
LossGrad scale_loss(const std::vector<double>& scales);

}  // namespace handsplat::ref
