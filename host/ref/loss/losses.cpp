// Double-precision references of the losses in include/handsplat/ref/loss/losses.hpp: SSIM by direct
// 2-D window sums (not separable, so it checks the kernels' separable passes independently), and the
// elementwise and per-Gaussian terms. Partners: kernels/loss/*.cl, tests/ref/test_loss_reference.cpp.
#include "handsplat/ref/loss/losses.hpp"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <stdexcept>
#include <string>

namespace handsplat::ref {
namespace {

double sign(double x) { return x > 0 ? 1.0 : (x < 0 ? -1.0 : 0.0); }

// out(y, x) = Σ_{dy,dx} W(dy) W(dx) in(y + dy, x + dx), zero outside: conv2d with padding = r. The
// window is symmetric, so this is also its own adjoint.
std::vector<double> window_sum(const std::vector<double>& in, int h, int w, const std::vector<double>& win) {
  const int r = static_cast<int>(win.size()) / 2;
  std::vector<double> out(in.size(), 0.0);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      double s = 0.0;
      for (int dy = -r; dy <= r; ++dy) {
        const int yy = y + dy;
        if (yy < 0 || yy >= h) continue;
        for (int dx = -r; dx <= r; ++dx) {
          const int xx = x + dx;
          if (xx < 0 || xx >= w) continue;
          s += win[dy + r] * win[dx + r] * in[static_cast<size_t>(yy) * w + xx];
        }
      }
      out[static_cast<size_t>(y) * w + x] = s;
    }
  return out;
}

}  // namespace

std::vector<double> gaussian_window(int size, double sigma) {
  if (size < 1 || size % 2 == 0) throw std::invalid_argument("gaussian_window: size must be odd and positive");
  std::vector<double> g(static_cast<size_t>(size));
  double sum = 0.0;
  for (int i = 0; i < size; ++i) {
    const double d = i - size / 2;
    g[i] = std::exp(-d * d / (2.0 * sigma * sigma));
    sum += g[i];
  }
  for (auto& v : g) v /= sum;
  return g;
}

LossGrad ssim_loss(const std::vector<double>& pred, const std::vector<double>& gt, const std::vector<double>& mask,
                   int channels, int height, int width, double c1, double c2) {
  const size_t P = static_cast<size_t>(height) * width;
  if (pred.size() != P * channels || gt.size() != P * channels || mask.size() != P)
    throw std::invalid_argument("ref::ssim_loss: size mismatch");
  LossGrad out;
  out.grad.assign(pred.size(), 0.0);
  double msum = 0.0;
  for (double m : mask) msum += m;
  if (msum <= 0.0) return out;
  const auto win = gaussian_window(11, 1.5);
  double acc = 0.0;
  for (int c = 0; c < channels; ++c) {
    std::vector<double> x(pred.begin() + c * P, pred.begin() + (c + 1) * P),
        y(gt.begin() + c * P, gt.begin() + (c + 1) * P);
    std::vector<double> xx(P), yy(P), xy(P);
    for (size_t p = 0; p < P; ++p) {
      xx[p] = x[p] * x[p];
      yy[p] = y[p] * y[p];
      xy[p] = x[p] * y[p];
    }
    const auto mx = window_sum(x, height, width, win), my = window_sum(y, height, width, win);
    const auto exx = window_sum(xx, height, width, win), eyy = window_sum(yy, height, width, win),
               exy = window_sum(xy, height, width, win);
    std::vector<double> a(P), b(P), cc(P);
    for (size_t p = 0; p < P; ++p) {
      const double sxx = exx[p] - mx[p] * mx[p], syy = eyy[p] - my[p] * my[p], sxy = exy[p] - mx[p] * my[p];
      const double A1 = 2 * mx[p] * my[p] + c1, A2 = 2 * sxy + c2;
      const double B1 = mx[p] * mx[p] + my[p] * my[p] + c1, B2 = sxx + syy + c2;
      const double s = A1 * A2 / (B1 * B2);
      acc += mask[p] * s;
      // s as a function of the raw moments (mx, Exx, Exy); see docs/losses.md for the derivation.
      const double g = -mask[p] / (channels * msum);
      // s/A1 = A2 r and s/A2 = A1 r (r = 1/(B1 B2)): finite where A2 = 0 (anti-correlated windows).
      const double r = 1.0 / (B1 * B2);
      a[p] = g * (2 * my[p] * r * (A2 - A1) + 2 * mx[p] * s * (1 / B2 - 1 / B1));
      b[p] = g * (-s / B2);
      cc[p] = g * (2 * A1 * r);
    }
    const auto ga = window_sum(a, height, width, win), gb = window_sum(b, height, width, win),
               gc = window_sum(cc, height, width, win);
    for (size_t p = 0; p < P; ++p) out.grad[c * P + p] = ga[p] + 2 * x[p] * gb[p] + y[p] * gc[p];
  }
  out.value = 1.0 - acc / (channels * msum);
  return out;
}

MaskLossD mask_loss(const std::vector<double>& pred, const std::vector<double>& gt, const std::vector<double>& mask,
                    const std::vector<double>& union_mask, int channels, int height, int width, bool l2, double w_in,
                    double w_bg, double n_in, double n_bg, const std::vector<double>& background) {
  const size_t P = static_cast<size_t>(height) * width, N = P * channels;
  if (pred.size() != N || gt.size() != N || mask.size() != P || union_mask.size() != P)
    throw std::invalid_argument("ref::mask_loss: size mismatch");
  MaskLossD out;
  out.grad.assign(N, 0.0);
  if (N == 0) return out;
  if (n_in <= 0) n_in = 1.0 / static_cast<double>(N);
  if (n_bg <= 0) n_bg = 1.0 / static_cast<double>(N);
  for (int c = 0; c < channels; ++c) {
    const double b = background.empty() ? 0.0 : background[std::min<size_t>(c, background.size() - 1)];
    for (size_t p = 0; p < P; ++p) {
      const size_t i = c * P + p;
      const double d = pred[i] - gt[i], e = pred[i] - b;
      out.in_mask += mask[p] * (l2 ? d * d : std::abs(d));
      out.background += (1.0 - union_mask[p]) * std::abs(e);
      out.grad[i] = w_in * n_in * mask[p] * (l2 ? 2 * d : sign(d)) + w_bg * n_bg * (1.0 - union_mask[p]) * sign(e);
    }
  }
  out.in_mask *= n_in;
  out.background *= n_bg;
  out.total = w_in * out.in_mask + w_bg * out.background;
  return out;
}

std::vector<double> mask_composite(const std::vector<double>& x, const std::vector<double>& mask, int channels,
                                   const std::vector<double>& background) {
  const size_t P = mask.size();
  if (channels < 1 || x.size() != P * channels) throw std::invalid_argument("ref::mask_composite: size mismatch");
  std::vector<double> out(x.size());
  for (int c = 0; c < channels; ++c) {
    const double b = background.empty() ? 0.0 : background[std::min<size_t>(c, background.size() - 1)];
    for (size_t p = 0; p < P; ++p) out[c * P + p] = mask[p] * x[c * P + p] + (1.0 - mask[p]) * b;
  }
  return out;
}

namespace {
void check_patch(const char* op, size_t image_size, int channels, int height, int width, int x0, int y0, int size) {
  if (channels < 1 || height < 0 || width < 0 || image_size != static_cast<size_t>(channels) * height * width)
    throw std::invalid_argument(std::string(op) + ": image size mismatch");
  if (size < 1 || x0 < 0 || y0 < 0 || x0 + size > width || y0 + size > height)
    throw std::invalid_argument(std::string(op) + ": window outside the image");
}
}  // namespace

std::vector<double> image_patch(const std::vector<double>& image, int channels, int height, int width, int x0, int y0,
                                int size) {
  check_patch("ref::image_patch", image.size(), channels, height, width, x0, y0, size);
  std::vector<double> out(static_cast<size_t>(channels) * size * size);
  for (int c = 0; c < channels; ++c)
    for (int y = 0; y < size; ++y)
      for (int x = 0; x < size; ++x)
        out[(static_cast<size_t>(c) * size + y) * size + x] =
            image[(static_cast<size_t>(c) * height + y0 + y) * width + x0 + x];
  return out;
}

void image_patch_add(const std::vector<double>& v_patch, int channels, int height, int width, int x0, int y0, int size,
                     std::vector<double>& v_image) {
  check_patch("ref::image_patch_add", v_image.size(), channels, height, width, x0, y0, size);
  if (v_patch.size() != static_cast<size_t>(channels) * size * size)
    throw std::invalid_argument("ref::image_patch_add: patch size mismatch");
  for (int c = 0; c < channels; ++c)
    for (int y = 0; y < size; ++y)
      for (int x = 0; x < size; ++x)
        v_image[(static_cast<size_t>(c) * height + y0 + y) * width + x0 + x] +=
            v_patch[(static_cast<size_t>(c) * size + y) * size + x];
}

LossGrad lbs_loss(const std::vector<double>& weights, const std::vector<double>& targets) {
  if (weights.size() != targets.size()) throw std::invalid_argument("ref::lbs_loss: size mismatch");
  LossGrad out;
  out.grad.assign(weights.size(), 0.0);
  if (weights.empty()) return out;
  const double n = static_cast<double>(weights.size());
  for (size_t i = 0; i < weights.size(); ++i) {
    const double d = weights[i] - targets[i];
    out.value += d * d / n;
    out.grad[i] = 2 * d / n;
  }
  return out;
}

LossGrad color_loss(const std::vector<double>& colors, int channels) {
  LossGrad out;
  out.grad.assign(colors.size(), 0.0);
  const size_t n = colors.size() / channels;
  if (n == 0) return out;
  const double N = static_cast<double>(n * channels);
  for (int k = 0; k < channels; ++k) {
    double mean = 0.0;
    for (size_t i = 0; i < n; ++i) mean += colors[i * channels + k];
    mean /= static_cast<double>(n);
    double sgn_sum = 0.0;
    for (size_t i = 0; i < n; ++i) {
      const double d = colors[i * channels + k] - mean;
      out.value += std::abs(d) / N;
      sgn_sum += sign(d);
    }
    // d/dc_j |c_i − mean| = sign_i (δ_ij − 1/n): each entry's own sign minus the mean sign.
    for (size_t i = 0; i < n; ++i)
      out.grad[i * channels + k] = (sign(colors[i * channels + k] - mean) - sgn_sum / static_cast<double>(n)) / N;
  }
  return out;
}

LossGrad scale_loss(const std::vector<double>& scales) {
  LossGrad out;
  out.grad.assign(scales.size(), 0.0);
  if (scales.empty()) return out;
  const double N = static_cast<double>(scales.size());
  for (size_t i = 0; i < scales.size(); ++i) {
    out.value += scales[i] * scales[i] / N;
    out.grad[i] = 2 * scales[i] / N;
  }
  return out;
}

}  // namespace handsplat::ref
