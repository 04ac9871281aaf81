// Double-precision reference of the LPIPS-VGG network (ref/nn/vgg.hpp): the layer operations and
// the whole forward/backward, which the device kernels (kernels/nn, kernels/loss/lpips.cl) are
// tested against, and which are themselves checked by finite differences (tests/ops/test_loss_lpips.cpp).
#include "handsplat/ref/nn/vgg.hpp"

#include <cmath>
#include <random>
#include <stdexcept>
#include <string>

namespace handsplat::ref::nn {

namespace {

[[noreturn]] void fail(const std::string& what) { throw std::invalid_argument("LPIPS/VGG: " + what); }

size_t sz(int c, int h, int w) { return static_cast<size_t>(c) * h * w; }

void check_size(const char* name, size_t got, size_t want) {
  if (got != want)
    fail(std::string(name) + " has " + std::to_string(got) + " values, expected " + std::to_string(want));
}

}  // namespace

LpipsWeights random_lpips_weights(const VggConfig& config, uint32_t seed) {
  config.validate();
  LpipsWeights w;
  w.config = config;
  std::mt19937 rng(seed);
  int cin = config.in_channels;
  for (const auto& block : config.blocks) {
    for (int cout : block) {
      ConvParams p;
      p.cin = cin;
      p.cout = cout;
      // He initialisation keeps activations O(1) through the depth, like trained VGG weights.
      std::normal_distribution<float> nd(0.f, std::sqrt(2.f / (9.f * cin)));
      p.weight.resize(static_cast<size_t>(cout) * cin * 9);
      for (auto& v : p.weight) v = nd(rng);
      std::uniform_real_distribution<float> ub(-0.1f, 0.1f);
      p.bias.resize(cout);
      for (auto& v : p.bias) v = ub(rng);
      w.convs.push_back(std::move(p));
      cin = cout;
    }
    std::uniform_real_distribution<float> ul(0.f, 1.f / std::sqrt(static_cast<float>(cin)));
    std::vector<float> lin(cin);
    for (auto& v : lin) v = ul(rng);
    w.lins.push_back(std::move(lin));
  }
  return w;
}

std::vector<double> conv3x3_forward(const std::vector<double>& in, int h, int w, const ConvParams& p, bool relu) {
  check_size("conv input", in.size(), sz(p.cin, h, w));
  std::vector<double> out(sz(p.cout, h, w));
  for (int co = 0; co < p.cout; ++co)
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        double acc = p.bias[co];
        for (int ci = 0; ci < p.cin; ++ci)
          for (int ky = 0; ky < 3; ++ky) {
            const int iy = y + ky - 1;
            if (iy < 0 || iy >= h) continue;
            for (int kx = 0; kx < 3; ++kx) {
              const int ix = x + kx - 1;
              if (ix < 0 || ix >= w) continue;
              acc += static_cast<double>(p.weight[((static_cast<size_t>(co) * p.cin + ci) * 3 + ky) * 3 + kx]) *
                     in[(static_cast<size_t>(ci) * h + iy) * w + ix];
            }
          }
        out[(static_cast<size_t>(co) * h + y) * w + x] = relu ? std::max(acc, 0.0) : acc;
      }
  return out;
}

std::vector<double> conv3x3_backward_input(const std::vector<double>& v_out, int h, int w, const ConvParams& p) {
  check_size("conv output gradient", v_out.size(), sz(p.cout, h, w));
  std::vector<double> v_in(sz(p.cin, h, w), 0.0);
  // Scatter form of out[co,y,x] += w[co,ci,ky,kx] * in[ci, y+ky-1, x+kx-1].
  for (int co = 0; co < p.cout; ++co)
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        const double g = v_out[(static_cast<size_t>(co) * h + y) * w + x];
        if (g == 0.0) continue;
        for (int ci = 0; ci < p.cin; ++ci)
          for (int ky = 0; ky < 3; ++ky) {
            const int iy = y + ky - 1;
            if (iy < 0 || iy >= h) continue;
            for (int kx = 0; kx < 3; ++kx) {
              const int ix = x + kx - 1;
              if (ix < 0 || ix >= w) continue;
              v_in[(static_cast<size_t>(ci) * h + iy) * w + ix] +=
                  g * p.weight[((static_cast<size_t>(co) * p.cin + ci) * 3 + ky) * 3 + kx];
            }
          }
      }
  return v_in;
}

void relu_backward(const std::vector<double>& out, std::vector<double>& v) {
  check_size("relu gradient", v.size(), out.size());
  for (size_t i = 0; i < v.size(); ++i)
    if (!(out[i] > 0.0)) v[i] = 0.0;
}

std::vector<double> maxpool2x2_forward(const std::vector<double>& in, int c, int h, int w) {
  check_size("maxpool input", in.size(), sz(c, h, w));
  const int ho = h / 2, wo = w / 2;
  std::vector<double> out(sz(c, ho, wo));
  for (int k = 0; k < c; ++k)
    for (int y = 0; y < ho; ++y)
      for (int x = 0; x < wo; ++x) {
        const double* r0 = &in[(static_cast<size_t>(k) * h + 2 * y) * w + 2 * x];
        const double* r1 = r0 + w;
        out[(static_cast<size_t>(k) * ho + y) * wo + x] = std::max(std::max(r0[0], r0[1]), std::max(r1[0], r1[1]));
      }
  return out;
}

std::vector<double> maxpool2x2_backward(const std::vector<double>& in, const std::vector<double>& v_out, int c, int h,
                                        int w) {
  const int ho = h / 2, wo = w / 2;
  check_size("maxpool input", in.size(), sz(c, h, w));
  check_size("maxpool output gradient", v_out.size(), sz(c, ho, wo));
  std::vector<double> v_in(sz(c, h, w), 0.0);
  for (int k = 0; k < c; ++k)
    for (int y = 0; y < ho; ++y)
      for (int x = 0; x < wo; ++x) {
        size_t best = (static_cast<size_t>(k) * h + 2 * y) * w + 2 * x;
        const size_t cand[4] = {best, best + 1, best + w, best + w + 1};
        for (size_t i : cand)
          if (in[i] > in[best]) best = i;
        v_in[best] += v_out[(static_cast<size_t>(k) * ho + y) * wo + x];
      }
  return v_in;
}

double lpips_layer_forward(const std::vector<double>& f0, const std::vector<double>& f1, const std::vector<float>& lin,
                           int c, int h, int w) {
  check_size("lpips f0", f0.size(), sz(c, h, w));
  check_size("lpips f1", f1.size(), sz(c, h, w));
  check_size("lpips lin", lin.size(), static_cast<size_t>(c));
  const size_t n = static_cast<size_t>(h) * w;
  if (n == 0) return 0.0;
  double total = 0.0;
  for (size_t i = 0; i < n; ++i) {
    double s0 = 0.0, s1 = 0.0;
    for (int k = 0; k < c; ++k) {
      s0 += f0[k * n + i] * f0[k * n + i];
      s1 += f1[k * n + i] * f1[k * n + i];
    }
    const double n0 = std::sqrt(s0) + kLpipsEps, n1 = std::sqrt(s1) + kLpipsEps;
    for (int k = 0; k < c; ++k) {
      const double d = f0[k * n + i] / n0 - f1[k * n + i] / n1;
      total += lin[k] * d * d;
    }
  }
  return total / static_cast<double>(n);
}

std::vector<double> lpips_layer_backward(const std::vector<double>& f0, const std::vector<double>& f1,
                                         const std::vector<float>& lin, int c, int h, int w, double v_loss) {
  check_size("lpips f0", f0.size(), sz(c, h, w));
  check_size("lpips f1", f1.size(), sz(c, h, w));
  const size_t n = static_cast<size_t>(h) * w;
  std::vector<double> v(f0.size(), 0.0);
  if (n == 0) return v;
  const double scale = v_loss / static_cast<double>(n);
  std::vector<double> a(c);
  for (size_t i = 0; i < n; ++i) {
    double s0 = 0.0, s1 = 0.0;
    for (int k = 0; k < c; ++k) {
      s0 += f0[k * n + i] * f0[k * n + i];
      s1 += f1[k * n + i] * f1[k * n + i];
    }
    const double r0 = std::sqrt(s0), n0 = r0 + kLpipsEps, n1 = std::sqrt(s1) + kLpipsEps;
    // a = dL/du0; u0 = f0 / (|f0| + eps) gives dL/df0 = a / n0 - f0 (a . f0) / (n0^2 |f0|),
    // whose second term vanishes as f0 -> 0 (it is bounded by |a| |f0| / n0^2).
    double af = 0.0;
    for (int k = 0; k < c; ++k) {
      a[k] = 2.0 * scale * lin[k] * (f0[k * n + i] / n0 - f1[k * n + i] / n1);
      af += a[k] * f0[k * n + i];
    }
    const double t = r0 > 0.0 ? af / (n0 * n0 * r0) : 0.0;
    for (int k = 0; k < c; ++k) v[k * n + i] = a[k] / n0 - f0[k * n + i] * t;
  }
  return v;
}

namespace {

struct Trace {
  std::vector<std::vector<double>> pool_in;            // per block: input of the pool (empty for block 0)
  std::vector<std::vector<std::vector<double>>> outs;  // per block, per conv: ReLU output
  std::vector<int> hs, ws;                             // per block spatial size
};

std::vector<double> scale_input(const std::vector<double>& x, int h, int w) {
  check_size("lpips image", x.size(), sz(3, h, w));
  std::vector<double> y(x.size());
  const size_t n = static_cast<size_t>(h) * w;
  for (int c = 0; c < 3; ++c)
    for (size_t i = 0; i < n; ++i) y[c * n + i] = (2.0 * x[c * n + i] - 1.0 - kLpipsShift[c]) / kLpipsScale[c];
  return y;
}

Trace features(const LpipsWeights& wt, const std::vector<double>& img, int h, int w) {
  Trace t;
  std::vector<double> cur = scale_input(img, h, w);
  int cin = 3;
  size_t k = 0;
  for (size_t b = 0; b < wt.config.blocks.size(); ++b) {
    if (b > 0) {
      t.pool_in.push_back(cur);
      cur = maxpool2x2_forward(cur, cin, h, w);
      h /= 2;
      w /= 2;
    } else {
      t.pool_in.emplace_back();
    }
    t.hs.push_back(h);
    t.ws.push_back(w);
    t.outs.emplace_back();
    for (int cout : wt.config.blocks[b]) {
      cur = conv3x3_forward(cur, h, w, wt.convs[k++], true);
      t.outs.back().push_back(cur);
      cin = cout;
    }
  }
  return t;
}

}  // namespace

double lpips_forward(const LpipsWeights& weights, const std::vector<double>& pred, const std::vector<double>& target,
                     int h, int w) {
  weights.validate();
  const Trace a = features(weights, pred, h, w), b = features(weights, target, h, w);
  double total = 0.0;
  for (size_t l = 0; l < weights.config.blocks.size(); ++l)
    total += lpips_layer_forward(a.outs[l].back(), b.outs[l].back(), weights.lins[l], weights.config.blocks[l].back(),
                                 a.hs[l], a.ws[l]);
  return total;
}

std::vector<double> lpips_backward(const LpipsWeights& weights, const std::vector<double>& pred,
                                   const std::vector<double>& target, int h, int w, double v_loss) {
  weights.validate();
  const Trace a = features(weights, pred, h, w), b = features(weights, target, h, w);
  const auto& blocks = weights.config.blocks;
  std::vector<double> v;  // gradient at the current block's last output
  int k = weights.config.conv_count();
  for (size_t l = blocks.size(); l-- > 0;) {
    const int c = blocks[l].back(), hl = a.hs[l], wl = a.ws[l];
    std::vector<double> g =
        lpips_layer_backward(a.outs[l].back(), b.outs[l].back(), weights.lins[l], c, hl, wl, v_loss);
    if (!v.empty())
      for (size_t i = 0; i < g.size(); ++i) g[i] += v[i];
    for (size_t j = blocks[l].size(); j-- > 0;) {
      --k;
      relu_backward(a.outs[l][j], g);
      g = conv3x3_backward_input(g, hl, wl, weights.convs[k]);
    }
    if (l > 0) g = maxpool2x2_backward(a.pool_in[l], g, weights.convs[k].cin, a.hs[l - 1], a.ws[l - 1]);
    v = std::move(g);
  }
  const size_t n = static_cast<size_t>(h) * w;
  for (int c = 0; c < 3; ++c)
    for (size_t i = 0; i < n; ++i) v[c * n + i] *= 2.0 / kLpipsScale[c];
  return v;
}

}  // namespace handsplat::ref::nn
