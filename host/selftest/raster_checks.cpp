// Selftest rows of the rasterizer: the forward image and the backward gradients against the
// double-precision render contract (host/ref/raster/), and the tile sort (RadixSort) against
// std::stable_sort. The scenes and weights are those of tests/ops/test_raster_{forward,backward}.cpp.
#include <fmt/format.h>

#include <algorithm>
#include <numeric>
#include <random>

#include "checks.hpp"
#include "handsplat/ops/raster/rasterizer.hpp"
#include "handsplat/ops/sort/radix_sort.hpp"
#include "handsplat/ref/raster/ambiguous_pixels.hpp"
#include "handsplat/ref/raster/random_scene.hpp"
#include "handsplat/ref/raster/rasterize.hpp"

namespace handsplat::selftest {
namespace {

// Device planar [C, H, W] to the reference's interleaved [H*W*C] order, and back.
std::vector<float> interleave(const std::vector<float>& planar, size_t pixels, int C) {
  std::vector<float> out(planar.size());
  for (size_t p = 0; p < pixels; ++p)
    for (int c = 0; c < C; ++c) out[p * C + c] = planar[c * pixels + p];
  return out;
}

// Skip flags per colour value (pixel-major, like the interleaved image).
std::vector<char> per_channel(const std::vector<char>& skip, int C) {
  std::vector<char> out(skip.size() * C);
  for (size_t p = 0; p < skip.size(); ++p)
    for (int c = 0; c < C; ++c) out[p * C + c] = skip[p];
  return out;
}

void forward_case(CheckContext& c, const ref::SceneSpec& s, const std::vector<float>& bg, ops::RasterShape shape) {
  const auto cam = ref::scene_camera(s);
  const auto g = ref::random_scene(s, cam);
  const auto gd = ref::to_double(g);
  ops::RasterOptions opt;
  opt.color = s.color;
  opt.shape = shape;
  const ops::HostImage got = c.device([&] {
    ops::Rasterizer r(c.ctx, opt);
    ops::DeviceGaussians dg;
    dg.upload(c.ctx, c.queue, g);
    ops::RasterFrame f;
    r.forward(c.queue, dg, cam, bg, f);
    return ops::Rasterizer::download(c.queue, f);
  });
  const auto want = ref::render_reference(cam, gd, std::vector<double>(bg.begin(), bg.end()));
  const auto skip = ref::ambiguous_pixels(cam, gd);
  const int C = s.color.output_channels();
  const size_t P = skip.size();
  c.compare.elementwise(interleave(got.color, P, C), want.color, ref::tol::kRasterImage, "color", per_channel(skip, C));
  c.compare.elementwise(got.alpha, want.alpha, ref::tol::kRasterImage, "alpha", skip);
  c.compare.elementwise(got.depth, want.depth, ref::tol::kRasterImage, "depth", skip);
}

// The backward tests' small scene: some Gaussians past the 1.3 clamp of the projection Jacobian.
ref::SceneSpec small_scene(unsigned seed) {
  ref::SceneSpec s;
  s.seed = seed;
  s.count = 120;
  s.width = 41;
  s.height = 29;
  s.log_scale_min = -3.5;
  s.log_scale_max = -2.0;
  s.frustum_margin = 1.4;
  return s;
}

void backward_case(CheckContext& c, const ref::SceneSpec& s, const std::vector<float>& bg, bool deterministic,
                   ops::RasterShape shape) {
  const auto cam = ref::scene_camera(s);
  const auto g = ref::random_scene(s, cam);
  const auto gd = ref::to_double(g);
  const int C = s.color.output_channels();
  const auto skip = ref::ambiguous_pixels(cam, gd);
  const size_t P = skip.size();
  // Random weights for L = Σ W·(colour, alpha, depth); threshold pixels carry none.
  std::mt19937 rng(s.seed + 100);
  std::uniform_real_distribution<float> u(-1.f, 1.f);
  std::vector<float> wc(P * C), wa(P), wd(P);
  for (size_t p = 0; p < P; ++p) {
    const float keep = skip[p] ? 0.f : 1.f;
    for (int k = 0; k < C; ++k) wc[k * P + p] = keep * u(rng);
    wa[p] = keep * u(rng);
    wd[p] = keep * 0.2f * u(rng);
  }
  ops::RasterOptions opt;
  opt.color = s.color;
  opt.deterministic = deterministic;
  opt.shape = shape;
  const raster::GaussianGrads got = c.device([&] {
    ops::Rasterizer r(c.ctx, opt);
    ops::DeviceGaussians dg;
    dg.upload(c.ctx, c.queue, g);
    ops::RasterFrame f;
    r.forward(c.queue, dg, cam, bg, f);
    ocl::DeviceBuffer<float> vc(c.ctx, c.queue, wc), va(c.ctx, c.queue, wa), vd(c.ctx, c.queue, wd);
    ops::DeviceGaussianGrads grads;
    r.backward(c.queue, dg, f, vc, &va, &vd, grads);
    return grads.download(c.queue);
  });
  std::vector<double> wci(P * C);
  for (size_t p = 0; p < P; ++p)
    for (int k = 0; k < C; ++k) wci[p * C + k] = wc[k * P + p];
  const auto want =
      ref::backward_reference(cam, gd, std::vector<double>(bg.begin(), bg.end()), wci, to_double(wa), to_double(wd));
  const auto t = ref::tol::kRasterGrad;
  c.compare.scaled_to_max(got.means, want.means, t, "v_means");
  c.compare.scaled_to_max(got.quats, want.quats, t, "v_quats");
  c.compare.scaled_to_max(got.scales, want.scales, t, "v_scales");
  c.compare.scaled_to_max(got.opacities, want.opacities, t, "v_opacities");
  c.compare.scaled_to_max(got.colors, want.colors, t, "v_colors");
}

// The shape this device renders with, and the other one (checked too in the full run).
ops::RasterShape own_shape(const CheckContext& c) { return ops::resolve_shape(ops::RasterShape::kAuto, c.ctx.info()); }
ops::RasterShape other_shape(ops::RasterShape s) {
  return s == ops::RasterShape::kPixel ? ops::RasterShape::kLanes : ops::RasterShape::kPixel;
}

}  // namespace

void check_raster_forward(CheckContext& c) {
  ref::SceneSpec s;
  s.count = 300;
  s.width = 45;  // not multiples of the tile
  s.height = 37;
  s.log_scale_min = -3.5;
  s.log_scale_max = -2.0;
  s.frustum_margin = 1.3;  // some Gaussians straddle or miss the image
  const auto shape = own_shape(c);
  forward_case(c, s, {0.1f, 0.2f, 0.3f}, shape);
  c.row.cases = fmt::format("{} shape: 300 Gaussians 45x37 RGB", ops::shape_name(shape));
  if (c.quick) return;
  s.seed = 13;
  s.count = 200;
  s.width = 40;
  s.height = 30;
  s.color = raster::ColorMode::sh(3);
  forward_case(c, s, {0.f, 0.f, 0.f}, shape);
  s.seed = 1;
  s.count = 150;
  s.width = 33;
  s.height = 20;
  s.color = raster::ColorMode::features(5);
  forward_case(c, s, {0.f, 1.f, 0.5f, -1.f, 2.f}, shape);
  forward_case(c, s, {0.f, 1.f, 0.5f, -1.f, 2.f}, other_shape(shape));
  c.row.cases += fmt::format("; SH 3; 5 features; 5 features in the {} shape", ops::shape_name(other_shape(shape)));
}

void check_raster_backward(CheckContext& c) {
  const auto shape = own_shape(c);
  backward_case(c, small_scene(2), {0.f, 0.f, 0.f}, false, shape);
  c.row.cases = fmt::format("{} shape: 120 Gaussians 41x29 RGB+alpha+depth", ops::shape_name(shape));
  if (c.quick) return;
  backward_case(c, small_scene(1), {0.2f, 0.4f, 0.6f}, true, shape);
  auto s = small_scene(23);
  s.color = raster::ColorMode::sh(3);
  backward_case(c, s, {0.1f, 0.1f, 0.1f}, false, shape);
  backward_case(c, small_scene(2), {0.f, 0.f, 0.f}, false, other_shape(shape));
  c.row.cases += fmt::format("; deterministic; SH 3; {} shape", ops::shape_name(other_shape(shape)));
}

void check_tile_sort(CheckContext& c) {
  std::mt19937 rng(11);
  std::vector<size_t> sizes = {1, 129, 5000};
  if (!c.quick) sizes.push_back(70001);
  ops::RadixSort sorter(c.ctx);
  for (size_t n : sizes) {
    for (int bits : {10, 32}) {
      std::vector<cl_uint> keys(n);
      std::uniform_int_distribution<uint64_t> u(0, bits == 32 ? 0xffffffffull : (1ull << bits) - 1);
      for (auto& k : keys) k = static_cast<cl_uint>(u(rng));
      std::vector<cl_uint> idx(n);
      std::iota(idx.begin(), idx.end(), 0u);
      std::stable_sort(idx.begin(), idx.end(), [&](cl_uint a, cl_uint b) { return keys[a] < keys[b]; });
      std::vector<cl_uint> want_k(n);
      for (size_t i = 0; i < n; ++i) want_k[i] = keys[idx[i]];
      std::vector<cl_uint> got_k, got_v;
      c.device([&] {
        ocl::DeviceBuffer<cl_uint> dk(c.ctx, c.queue, keys), dv(c.ctx, n), sk(c.ctx, n), sv(c.ctx, n);
        sorter.iota(c.queue, dv, n);
        sorter.sort(c.queue, dk, dv, sk, sv, n, bits);
        got_k = dk.read(c.queue);
        got_v = dv.read(c.queue);
        return 0;
      });
      c.compare.exact(got_v, idx, fmt::format("values (n {}, {} bits)", n, bits));
      c.compare.exact(got_k, want_k, fmt::format("keys (n {}, {} bits)", n, bits));
    }
  }
  std::string label;
  for (size_t n : sizes) label += (label.empty() ? "" : "/") + std::to_string(n);
  c.row.cases = label + " keys, 10 and 32 bits";
}

}  // namespace handsplat::selftest
