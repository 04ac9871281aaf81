// The device rasterizer's backward pass against the double-precision reference gradient
// (host/ref/raster/, itself checked against central finite differences in tests/ref/), for RGB,
// five feature channels and SH degrees 0-3, with weights on colour, alpha and depth; and the
// run-to-run bit-identity of the gradients.
#include <gtest/gtest.h>

#include <random>

#include "handsplat/ref/tolerances.hpp"
#include "support/cl_fixture.hpp"
#include "support/raster_compare.hpp"
#include "support/raster_scenes.hpp"

namespace handsplat::test {
namespace {

// Shared with `handsplat selftest`; the reasons are in handsplat/ref/tolerances.hpp.
constexpr double kGradRtol = ref::tol::kRasterGrad.rtol;
constexpr double kGradAtolRel = ref::tol::kRasterGrad.atol_rel;

struct Weights {
  std::vector<float> color, alpha, depth;
};

Weights random_weights(int w, int h, int c, unsigned seed, const std::vector<char>& skip) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-1.f, 1.f);
  const size_t P = static_cast<size_t>(w) * h;
  Weights out{std::vector<float>(P * c), std::vector<float>(P), std::vector<float>(P)};
  for (size_t p = 0; p < P; ++p) {
    const float keep = skip[p] ? 0.f : 1.f;  // threshold pixels carry no gradient
    for (int k = 0; k < c; ++k) out.color[k * P + p] = keep * u(rng);
    out.alpha[p] = keep * u(rng);
    out.depth[p] = keep * 0.2f * u(rng);
  }
  return out;
}

// Every case runs in both compositing shapes (ops::RasterShape), as in test_raster_forward.cpp.
class RasterBackward : public ClTest, public ::testing::WithParamInterface<ops::RasterShape> {
 protected:
  static ops::RasterOptions options() {
    ops::RasterOptions o;
    o.shape = GetParam();
    return o;
  }
  raster::GaussianGrads device_grads(const raster::Gaussians& g, const raster::Camera& cam,
                                     const std::vector<float>& bg, const ops::RasterOptions& opt, const Weights& w,
                                     bool with_alpha_depth) {
    return device_grads(ctx_, queue_, g, cam, bg, opt, w, with_alpha_depth);
  }
  static raster::GaussianGrads device_grads(ocl::Context& ctx, ocl::Queue& q, const raster::Gaussians& g,
                                            const raster::Camera& cam, const std::vector<float>& bg,
                                            const ops::RasterOptions& opt, const Weights& w, bool with_alpha_depth,
                                            int* backward_batch = nullptr) {
    ops::Rasterizer r(ctx, opt);
    ops::DeviceGaussians dg;
    dg.upload(ctx, q, g);
    ops::RasterFrame f;
    r.forward(q, dg, cam, bg, f);
    ocl::DeviceBuffer<float> vc(ctx, q, w.color), va(ctx, q, w.alpha), vd(ctx, q, w.depth);
    ops::DeviceGaussianGrads grads;
    r.backward(q, dg, f, vc, with_alpha_depth ? &va : nullptr, with_alpha_depth ? &vd : nullptr, grads);
    if (backward_batch) *backward_batch = r.backward_batch();
    return grads.download(q);
  }

  void compare(const SceneSpec& spec, const std::vector<float>& bg, bool with_alpha_depth, bool deterministic = false) {
    const auto cam = scene_camera(spec);
    const auto g = random_scene(spec, cam);
    const auto gd = ref::to_double(g);
    const int C = spec.color.output_channels();
    const auto skip = ambiguous_pixels(cam, gd);
    const auto w = random_weights(cam.width, cam.height, C, spec.seed + 100, skip);
    ops::RasterOptions opt = options();
    opt.color = spec.color;
    opt.deterministic = deterministic;
    const auto got = device_grads(g, cam, bg, opt, w, with_alpha_depth);
    // The reference takes interleaved [H*W*C] colour weights.
    const size_t P = static_cast<size_t>(cam.width) * cam.height;
    std::vector<double> wc(P * C), wa, wd;
    for (size_t p = 0; p < P; ++p)
      for (int c = 0; c < C; ++c) wc[p * C + c] = w.color[c * P + p];
    if (with_alpha_depth) {
      wa.assign(w.alpha.begin(), w.alpha.end());
      wd.assign(w.depth.begin(), w.depth.end());
    }
    const auto want = ref::backward_reference(cam, gd, std::vector<double>(bg.begin(), bg.end()), wc, wa, wd);
    const std::string what = "seed " + std::to_string(spec.seed) + " ";
    expect_grads_near(got.means, want.means, kGradRtol, kGradAtolRel, what + "v_means");
    expect_grads_near(got.quats, want.quats, kGradRtol, kGradAtolRel, what + "v_quats");
    expect_grads_near(got.scales, want.scales, kGradRtol, kGradAtolRel, what + "v_scales");
    expect_grads_near(got.opacities, want.opacities, kGradRtol, kGradAtolRel, what + "v_opacities");
    expect_grads_near(got.colors, want.colors, kGradRtol, kGradAtolRel, what + "v_colors");
  }
};

SceneSpec small_scene(unsigned seed) {
  SceneSpec s;
  s.seed = seed;
  s.count = 120;
  s.width = 41;
  s.height = 29;
  s.log_scale_min = -3.5;
  s.log_scale_max = -2.0;
  s.frustum_margin = 1.4;  // the 1.3 clamp of the projection Jacobian binds for some
  return s;
}

TEST_P(RasterBackward, RgbColourOnlyMatchesReference) { compare(small_scene(1), {0.2f, 0.4f, 0.6f}, false); }

TEST_P(RasterBackward, RgbWithAlphaAndDepthMatchesReference) { compare(small_scene(2), {0.f, 0.f, 0.f}, true); }

// Four ragged tiles and a few Gaussians: the case the Oclgrind pass runs in the pixel shape, whose
// 256-item groups cost it seconds per tile.
TEST_P(RasterBackward, TinySceneMatchesReference) {
  auto s = small_scene(4);
  s.count = 30;
  s.width = 20;
  s.height = 18;
  compare(s, {0.1f, 0.f, 0.3f}, true);
}

TEST_P(RasterBackward, DeterministicModeMatchesReference) {
  compare(small_scene(1), {0.2f, 0.4f, 0.6f}, false, true);
  compare(small_scene(2), {0.f, 0.f, 0.f}, true, true);
}

TEST_P(RasterBackward, FiveFeatureChannelsMatchReference) {
  auto s = small_scene(3);
  s.color = raster::ColorMode::features(5);
  compare(s, {0.f, 0.1f, 0.2f, 0.3f, 0.4f}, true);
}

TEST_P(RasterBackward, ShDegrees0To3MatchReference) {
  for (int deg = 0; deg <= 3; ++deg) {
    auto s = small_scene(20 + deg);
    s.color = raster::ColorMode::sh(deg);
    compare(s, {0.1f, 0.1f, 0.1f}, true);
  }
}

TEST_P(RasterBackward, GradientsAreBitIdenticalRunToRun) {
  // Many Gaussians per tile, so the sums and the atomic adds have something to reorder; small
  // enough for rusticl's llvmpipe (7 s in the lanes shape there, 3 s in the pixel shape).
  SceneSpec s;
  s.count = 800;
  s.width = 64;
  s.height = 56;
  const auto cam = scene_camera(s);
  const auto g = random_scene(s, cam);
  const auto w =
      random_weights(cam.width, cam.height, 3, 9, std::vector<char>(static_cast<size_t>(cam.width) * cam.height, 0));
  ops::RasterOptions det = options();
  det.deterministic = true;
  const auto a = device_grads(g, cam, {0.f, 0.f, 0.f}, det, w, true);
  const auto b = device_grads(g, cam, {0.f, 0.f, 0.f}, det, w, true);
  EXPECT_EQ(a.means, b.means);
  EXPECT_EQ(a.quats, b.quats);
  EXPECT_EQ(a.scales, b.scales);
  EXPECT_EQ(a.opacities, b.opacities);
  EXPECT_EQ(a.colors, b.colors);
  // The atomic mode adds the same per-tile partials in another order: equal up to rounding. A float
  // sum of the ~tens of tiles' partials per Gaussian moves by a few ulp of its largest term when
  // reordered, and cancellation can make that large against a small total: 1e-4 relative plus 1e-6
  // of the buffer's largest entry.
  constexpr double kReorderRtol = 1e-4, kReorderAtolRel = 1e-6;
  const auto c = device_grads(g, cam, {0.f, 0.f, 0.f}, options(), w, true);
  auto near_det = [&](const std::vector<float>& got, const std::vector<float>& want, const std::string& what) {
    expect_grads_near(got, std::vector<double>(want.begin(), want.end()), kReorderRtol, kReorderAtolRel, what);
  };
  near_det(c.means, a.means, "atomic v_means");
  near_det(c.opacities, a.opacities, "atomic v_opacities");
  near_det(c.colors, a.colors, "atomic v_colors");
}

// A device with 32 KiB of local memory (the OpenCL 1.2 minimum; rusticl, Oclgrind, many mobile
// GPUs) cannot stage 64 Gaussians' partials for 16 rows: the backward pass walks in smaller batches,
// which changes no partial, so deterministic gradients stay bit-identical to the default shape's.
TEST_P(RasterBackward, SmallLocalMemoryGetsASmallerBatchAndTheSameGradients) {
  const auto s = small_scene(1);
  const auto cam = scene_camera(s);
  const auto g = random_scene(s, cam);
  const auto w =
      random_weights(cam.width, cam.height, 3, 5, std::vector<char>(static_cast<size_t>(cam.width) * cam.height, 0));
  ops::RasterOptions det = options();
  det.deterministic = true;
  ocl::ContextOptions small_options;
  small_options.max_local_mem_bytes = 32 * 1024;
  ocl::Context small(small_options);
  ocl::Queue small_queue = small.make_queue();
  int full_batch = 0, small_batch = 0;
  const auto a = device_grads(ctx_, queue_, g, cam, {0.f, 0.f, 0.f}, det, w, true, &full_batch);
  const auto b = device_grads(small, small_queue, g, cam, {0.f, 0.f, 0.f}, det, w, true, &small_batch);
  // 32 KiB holds 16-32 Gaussians' partials for 16 rows, but only 1-2 for 256 pixels.
  const bool pixel = GetParam() == ops::RasterShape::kPixel;
  if (!pixel && ctx_.info().local_mem_bytes >= 64 * 1024) EXPECT_EQ(full_batch, 64);
  EXPECT_LT(small_batch, 64);
  EXPECT_LE(small_batch, full_batch);
  EXPECT_GE(small_batch, pixel ? 1 : 16);
  EXPECT_EQ(a.means, b.means);
  EXPECT_EQ(a.quats, b.quats);
  EXPECT_EQ(a.scales, b.scales);
  EXPECT_EQ(a.opacities, b.opacities);
  EXPECT_EQ(a.colors, b.colors);
}

TEST_P(RasterBackward, NoShapeFitsTheLocalMemoryNamesKernelNeedAndLimit) {
  SceneSpec s;
  s.count = 10;
  const auto cam = scene_camera(s);
  const auto g = random_scene(s, cam);
  const auto w =
      random_weights(cam.width, cam.height, 3, 1, std::vector<char>(static_cast<size_t>(cam.width) * cam.height, 0));
  // The forward pass fits (with 8 Gaussians a batch for 16 rows, 16 for 256 pixels); one Gaussian's
  // partials for every work-item do not.
  const cl_ulong limit = GetParam() == ops::RasterShape::kPixel ? 2048 : 512;
  ocl::ContextOptions tiny_options;
  tiny_options.max_local_mem_bytes = limit;
  ocl::Context tiny(tiny_options);
  ocl::Queue tiny_queue = tiny.make_queue();
  try {
    device_grads(tiny, tiny_queue, g, cam, {0.f, 0.f, 0.f}, options(), w, false);
    FAIL() << "expected an error";
  } catch (const std::runtime_error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("rasterize_backward"), std::string::npos) << msg;
    EXPECT_NE(msg.find("bytes of local memory"), std::string::npos) << msg;
    EXPECT_NE(msg.find("the device has " + std::to_string(limit)), std::string::npos) << msg;
  }
}

TEST_P(RasterBackward, EmptySceneAndCulledGaussiansGetZeroGradients) {
  SceneSpec s;
  s.count = 20;
  const auto cam = scene_camera(s);
  auto g = random_scene(s, cam);
  for (size_t i = 0; i < g.size(); ++i) g.means[i * 3 + 2] = -5.f;  // all behind the camera
  const auto w =
      random_weights(cam.width, cam.height, 3, 1, std::vector<char>(static_cast<size_t>(cam.width) * cam.height, 0));
  const auto grads = device_grads(g, cam, {0.f, 0.f, 0.f}, options(), w, true);
  for (float v : grads.means) ASSERT_EQ(v, 0.f);
  for (float v : grads.opacities) ASSERT_EQ(v, 0.f);
  const auto none = device_grads(raster::Gaussians{}, cam, {0.f, 0.f, 0.f}, options(), w, true);
  EXPECT_TRUE(none.means.empty());
}

INSTANTIATE_TEST_SUITE_P(Shapes, RasterBackward, ::testing::Values(ops::RasterShape::kLanes, ops::RasterShape::kPixel),
                         [](const auto& info) { return std::string(ops::shape_name(info.param)); });

}  // namespace
}  // namespace handsplat::test
