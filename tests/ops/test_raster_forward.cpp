// The device rasterizer's forward pass against the double-precision reference of the render
// contract (host/ref/raster/), stage by stage where both have the stage: sorted tile lists exact
// against std::stable_sort, tile ranges covering every contributing pixel, images within
// kImageAtol/kImageRtol away from thresholds, identical images across tile sizes, edge cases.
#include <gtest/gtest.h>

#include <algorithm>
#include <limits>
#include <map>
#include <set>

#include "handsplat/ref/tolerances.hpp"
#include "support/cl_fixture.hpp"
#include "support/raster_compare.hpp"
#include "support/raster_scenes.hpp"

namespace handsplat::test {
namespace {

// Shared with `handsplat selftest`; the reasons are in handsplat/ref/tolerances.hpp.
constexpr double kImageAtol = ref::tol::kRasterImage.atol;
constexpr double kImageRtol = ref::tol::kRasterImage.rtol;

// Every case runs in both compositing shapes (ops::RasterShape): the CPU shape of float vectors
// per tile row and the GPU shape of one work-item per pixel, on whatever device runs the tests.
class RasterForward : public ClTest, public ::testing::WithParamInterface<ops::RasterShape> {
 protected:
  static ops::RasterOptions options() {
    ops::RasterOptions o;
    o.shape = GetParam();
    return o;
  }
  void compare(const SceneSpec& spec, const ops::RasterOptions& opt, const std::vector<float>& bg) {
    const auto cam = scene_camera(spec);
    const auto g = random_scene(spec, cam);
    compare(g, cam, opt, bg, "scene seed " + std::to_string(spec.seed));
  }
  void compare(const raster::Gaussians& g, const raster::Camera& cam, const ops::RasterOptions& opt,
               const std::vector<float>& bg, const std::string& what) {
    const auto gd = ref::to_double(g);
    const std::vector<double> bgd(bg.begin(), bg.end());
    const auto want = ref::render_reference(cam, gd, bgd);
    const auto got = render_device(ctx_, queue_, g, cam, bg, opt);
    const auto skip = ambiguous_pixels(cam, gd);
    const size_t skipped = std::count(skip.begin(), skip.end(), 1);
    EXPECT_LT(skipped, skip.size() / 50 + 1) << what << ": too many threshold pixels for a meaningful test";
    expect_image_near(got, want, skip, kImageAtol, kImageRtol, what);
  }
};

TEST_P(RasterForward, MatchesReferenceWithRgbFeatures) {
  for (unsigned seed : {1u, 2u, 3u}) {
    SceneSpec s;
    s.seed = seed;
    s.count = 300;
    s.width = 45;  // not multiples of the tile
    s.height = 37;
    s.log_scale_min = -3.5;
    s.log_scale_max = -2.0;
    s.frustum_margin = 1.3;  // some Gaussians straddle or miss the image
    compare(s, options(), {0.1f, 0.2f, 0.3f});
  }
}

TEST_P(RasterForward, MatchesReferenceWithFiveFeatureChannels) {
  SceneSpec s;
  s.color = raster::ColorMode::features(5);
  s.count = 150;
  s.width = 33;
  s.height = 20;
  ops::RasterOptions opt = options();
  opt.color = s.color;
  compare(s, opt, {0.f, 1.f, 0.5f, -1.f, 2.f});
}

TEST_P(RasterForward, MatchesReferenceWithShDegrees0To3) {
  for (int deg = 0; deg <= 3; ++deg) {
    SceneSpec s;
    s.color = raster::ColorMode::sh(deg);
    s.count = 200;
    s.width = 40;
    s.height = 30;
    s.seed = 10 + deg;
    ops::RasterOptions opt = options();
    opt.color = s.color;
    compare(s, opt, {0.f, 0.f, 0.f});
  }
}

TEST_P(RasterForward, ImagesAreIdenticalAcrossTileHeights) {
  SceneSpec s;
  s.count = 400;
  s.width = 50;
  s.height = 41;
  const auto cam = scene_camera(s);
  const auto g = random_scene(s, cam);
  const std::vector<float> bg = {0.3f, 0.3f, 0.3f};
  ops::RasterOptions base = options();
  const auto want = render_device(ctx_, queue_, g, cam, bg, base);
  for (int th : {1, 4, 8, 13, 32}) {
    ops::RasterOptions o = options();
    o.tile_height = th;
    o.batch = th == 13 ? 17 : 64;
    const auto got = render_device(ctx_, queue_, g, cam, bg, o);
    EXPECT_EQ(got.color, want.color) << "tile height " << th;
    EXPECT_EQ(got.alpha, want.alpha) << "tile height " << th;
    EXPECT_EQ(got.depth, want.depth) << "tile height " << th;
  }
}

TEST_P(RasterForward, OtherTileWidthsAgreeWithinRounding) {
  // Lane width changes the vector exp() the device library picks, which may round differently
  // in the last bit; the composited result must still agree far below the reference tolerance.
  SceneSpec s;
  s.count = 300;
  s.width = 37;
  s.height = 29;
  const auto cam = scene_camera(s);
  const auto g = random_scene(s, cam);
  const std::vector<float> bg = {0.f, 0.f, 0.f};
  const auto want = render_device(ctx_, queue_, g, cam, bg, options());
  for (int tw : {4, 8}) {
    ops::RasterOptions o = options();
    o.tile_width = tw;
    const auto got = render_device(ctx_, queue_, g, cam, bg, o);
    const auto skip = ambiguous_pixels(cam, ref::to_double(g));
    for (size_t p = 0; p < got.alpha.size(); ++p) {
      if (skip[p]) continue;
      ASSERT_NEAR(got.alpha[p], want.alpha[p], 1e-6) << "tile width " << tw << " pixel " << p;
      for (int c = 0; c < 3; ++c)
        ASSERT_NEAR(got.color[c * got.alpha.size() + p], want.color[c * got.alpha.size() + p], 1e-6);
    }
  }
}

// Stage check: every tile's list equals std::stable_sort by (depth key, index) of the Gaussians
// whose tile rectangle holds the tile, and every pixel's reference contributors are in its list.
TEST_P(RasterForward, TileListsAreExactAndCoverEveryContributingPixel) {
  SceneSpec s;
  s.count = 500;
  s.width = 70;
  s.height = 52;
  s.frustum_margin = 1.2;
  const auto cam = scene_camera(s);
  const auto g = random_scene(s, cam);
  ops::Rasterizer r(ctx_, options());
  ops::DeviceGaussians dg;
  dg.upload(ctx_, queue_, g);
  ops::RasterFrame f;
  const std::vector<float> bg = {0.f, 0.f, 0.f};
  r.forward(queue_, dg, cam, bg, f);
  const auto rect = f.tile_rect.read(queue_);
  const auto touched = f.tiles_touched.read(queue_);
  const auto depth = f.depths.read(queue_);
  const auto ranges = f.ranges.read(queue_);
  const auto vals = f.pair_vals.read(queue_);
  const auto pair_g = f.pair_gaussian.read(queue_);
  const auto keys = f.pair_keys.read(queue_);
  ASSERT_TRUE(std::is_sorted(keys.begin(), keys.end()));
  const int tx = f.tiles_x, ty = f.tiles_y;
  std::vector<std::vector<cl_uint>> want_lists(static_cast<size_t>(tx) * ty);
  for (size_t i = 0; i < g.size(); ++i) {
    if (!touched[i]) continue;
    for (int y = rect[i * 4 + 2]; y < rect[i * 4 + 3]; ++y)
      for (int x = rect[i * 4 + 0]; x < rect[i * 4 + 1]; ++x) want_lists[y * tx + x].push_back(static_cast<cl_uint>(i));
  }
  size_t total = 0;
  for (auto& list : want_lists) {
    std::stable_sort(list.begin(), list.end(), [&](cl_uint a, cl_uint b) { return depth[a] < depth[b]; });
    total += list.size();
  }
  ASSERT_EQ(total, f.pairs);
  for (int t = 0; t < tx * ty; ++t) {
    std::vector<cl_uint> got;
    for (cl_uint k = ranges[t * 2]; k < ranges[t * 2 + 1]; ++k) got.push_back(pair_g[vals[k]]);
    ASSERT_EQ(got, want_lists[t]) << "tile " << t;
  }
  ref::RenderOptions ro;
  ro.record_contributors = true;
  const auto want = ref::render_reference(cam, ref::to_double(g), {0, 0, 0}, ro);
  size_t checked = 0;
  for (int j = 0; j < cam.height; ++j)
    for (int i = 0; i < cam.width; ++i) {
      const auto& list = want_lists[(j / 16) * tx + i / 16];
      const std::set<cl_uint> in_tile(list.begin(), list.end());
      for (int k : want.contributors[static_cast<size_t>(j) * cam.width + i]) {
        ASSERT_TRUE(in_tile.count(static_cast<cl_uint>(k)))
            << "Gaussian " << k << " contributes to pixel (" << i << "," << j << ") but is not binned to its tile";
        ++checked;
      }
    }
  EXPECT_GT(checked, 1000u);
}

TEST_P(RasterForward, EmptySceneGivesBackground) {
  raster::Gaussians g;
  SceneSpec s;
  const auto cam = scene_camera(s);
  const auto img = render_device(ctx_, queue_, g, cam, {0.25f, 0.5f, 1.f}, options());
  const size_t P = static_cast<size_t>(cam.width) * cam.height;
  for (size_t p = 0; p < P; ++p) {
    ASSERT_EQ(img.color[p], 0.25f);
    ASSERT_EQ(img.color[P + p], 0.5f);
    ASSERT_EQ(img.color[2 * P + p], 1.f);
    ASSERT_EQ(img.alpha[p], 0.f);
    ASSERT_EQ(img.depth[p], 0.f);
  }
}

raster::Gaussians one_gaussian(float x, float y, float z, float scale, float opacity) {
  raster::Gaussians g;
  g.resize(1);
  g.means = {x, y, z};
  g.quats = {1, 0, 0, 0};
  g.scales = {scale, scale, scale};
  g.opacities = {opacity};
  g.colors = {0.9f, 0.5f, 0.1f};
  return g;
}

raster::Camera simple_camera(int w, int h) {
  raster::Camera c;
  c.width = w;
  c.height = h;
  c.fx = c.fy = 0.8 * w;
  c.cx = 0.5 * w;
  c.cy = 0.5 * h;
  return c;
}

TEST_P(RasterForward, SingleGaussianAndOnePixelImage) {
  compare(one_gaussian(0.01f, -0.02f, 3.f, 0.05f, 0.7f), simple_camera(19, 23), options(), {0.f, 0.f, 0.f},
          "one Gaussian");
  compare(one_gaussian(0.f, 0.f, 3.f, 0.5f, 0.7f), simple_camera(1, 1), options(), {0.2f, 0.2f, 0.2f}, "1x1 image");
}

TEST_P(RasterForward, BehindTheCameraAndOffScreenAreCulled) {
  raster::Gaussians g = one_gaussian(0.f, 0.f, -2.f, 0.3f, 0.9f);  // behind
  const auto off = one_gaussian(50.f, 0.f, 2.f, 0.01f, 0.9f);      // far right of the frustum
  g.resize(2);
  for (int k = 0; k < 3; ++k)
    g.means[3 + k] = off.means[k], g.scales[3 + k] = off.scales[k], g.colors[3 + k] = off.colors[k];
  for (int k = 0; k < 4; ++k) g.quats[4 + k] = off.quats[k];
  g.opacities[1] = 0.9f;
  const auto cam = simple_camera(32, 32);
  size_t pairs = 99;
  const auto img = render_device(ctx_, queue_, g, cam, {0.f, 0.f, 0.f}, {}, &pairs);
  EXPECT_EQ(pairs, 0u);
  for (float a : img.alpha) ASSERT_EQ(a, 0.f);
}

TEST_P(RasterForward, OneGaussianCoveringTheWholeImage) {
  compare(one_gaussian(0.f, 0.f, 1.f, 2.f, 0.5f), simple_camera(67, 45), options(), {0.f, 1.f, 0.f}, "covering");
}

TEST_P(RasterForward, OpaqueStackStopsAtTheTransmittanceThreshold) {
  // Ten nearly opaque Gaussians on the axis, each leaving T·(1 − α) ≈ T·0.016 at the pixel nearest
  // the centre: T ≈ 2.5e-4 after two, and the third would take it below 1e-4, so the pixel stops.
  raster::Gaussians g;
  g.resize(10);
  for (int i = 0; i < 10; ++i) {
    const auto one = one_gaussian(0.f, 0.f, 2.f + 0.1f * i, 0.4f, 0.9999f);
    for (int k = 0; k < 3; ++k) g.means[i * 3 + k] = one.means[k], g.scales[i * 3 + k] = one.scales[k];
    for (int k = 0; k < 4; ++k) g.quats[i * 4 + k] = one.quats[k];
    g.opacities[i] = one.opacities[0];
    g.colors[i * 3 + 0] = 0.1f * i, g.colors[i * 3 + 1] = 1.f - 0.1f * i, g.colors[i * 3 + 2] = 0.5f;
  }
  const auto cam = simple_camera(24, 24);
  compare(g, cam, {}, {1.f, 1.f, 1.f}, "opaque stack");
  const auto img = render_device(ctx_, queue_, g, cam, {1.f, 1.f, 1.f}, options());
  const size_t centre = 12 * 24 + 12;
  EXPECT_EQ(img.count[centre], 2u);  // stopped before the third
  EXPECT_GT(img.alpha[centre], 0.999f);
  EXPECT_LT(img.alpha[centre], 1.f - 1e-4f);
}

TEST_P(RasterForward, ZeroAndHugeScalesAndUnnormalisedQuaternions) {
  auto g = one_gaussian(0.f, 0.f, 3.f, 0.f, 0.8f);  // zero scale: Σ₂ = 0.3 I, a sub-pixel dot
  compare(g, simple_camera(16, 16), options(), {0.f, 0.f, 0.f}, "zero scale");
  g = one_gaussian(0.f, 0.f, 3.f, 1e3f, 0.8f);  // huge: a near-constant veil
  compare(g, simple_camera(20, 12), options(), {0.f, 0.f, 0.f}, "huge scale");
  SceneSpec s;
  s.count = 100;
  const auto cam = scene_camera(s);
  auto a = random_scene(s, cam);
  auto b = a;
  for (size_t i = 0; i < b.quats.size(); ++i) b.quats[i] *= 3.7f;
  const auto ia = render_device(ctx_, queue_, a, cam, {0.f, 0.f, 0.f}, options());
  const auto ib = render_device(ctx_, queue_, b, cam, {0.f, 0.f, 0.f}, options());
  for (size_t p = 0; p < ia.alpha.size(); ++p) ASSERT_NEAR(ia.alpha[p], ib.alpha[p], 1e-5);
}

TEST_P(RasterForward, NonFiniteInputsAreRejected) {
  SceneSpec s;
  s.count = 10;
  const auto cam = scene_camera(s);
  for (int field = 0; field < 5; ++field) {
    auto g = random_scene(s, cam);
    const float nan = std::numeric_limits<float>::quiet_NaN();
    std::vector<float>* v[] = {&g.means, &g.quats, &g.scales, &g.opacities, &g.colors};
    (*v[field])[field] = field == 2 ? std::numeric_limits<float>::infinity() : nan;
    try {
      render_device(ctx_, queue_, g, cam, {0.f, 0.f, 0.f}, options());
      FAIL() << "expected an error for field " << field;
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find("1 of 10 Gaussians"), std::string::npos) << e.what();
    }
  }
}

TEST_P(RasterForward, BadCameraAndOptionsAreRejected) {
  auto cam = simple_camera(16, 16);
  cam.width = 0;
  EXPECT_THROW(render_device(ctx_, queue_, {}, cam, {0.f, 0.f, 0.f}, options()), std::invalid_argument);
  cam = simple_camera(16, 16);
  cam.height = 16385;
  EXPECT_THROW(render_device(ctx_, queue_, {}, cam, {0.f, 0.f, 0.f}, options()), std::invalid_argument);
  ops::RasterOptions o = options();
  o.tile_width = 5;
  EXPECT_THROW(ops::Rasterizer(ctx_, o), std::invalid_argument);
  EXPECT_THROW(render_device(ctx_, queue_, {}, simple_camera(4, 4), {0.f}, options()), std::invalid_argument);
}

INSTANTIATE_TEST_SUITE_P(Shapes, RasterForward, ::testing::Values(ops::RasterShape::kLanes, ops::RasterShape::kPixel),
                         [](const auto& info) { return std::string(ops::shape_name(info.param)); });

}  // namespace
}  // namespace handsplat::test
