// LPIPS on windows inside the mask (train/lpips_patches.hpp, train/image_terms.hpp): the draw follows
// the released code's sampler (distinct mask pixels as centres with probability in_mask, anywhere
// otherwise) and stays inside the frame at its edges, for tiny masks, empty masks and frames smaller
// than a window; ImageTerms' LPIPS over the drawn windows matches the double reference (the mean of
// LPIPS over the windows of the composites), its gradient matches that reference's and the reference
// matches central finite differences, overlapping windows included; bad settings are refused by name.
#include <gtest/gtest.h>

#include <cmath>
#include <optional>
#include <set>
#include <vector>

#include "handsplat/ref/loss/losses.hpp"
#include "handsplat/ref/nn/vgg.hpp"
#include "handsplat/ref/tolerances.hpp"
#include "handsplat/train/config.hpp"
#include "handsplat/train/image_terms.hpp"
#include "handsplat/train/lpips_patches.hpp"
#include "handsplat/train/run_state.hpp"
#include "support/cl_fixture.hpp"
#include "support/finite_diff.hpp"
#include "support/random_data.hpp"

namespace handsplat::test {
namespace {

namespace rn = ref::nn;

// The hash the trainer draws with, for one (iteration, slot).
std::function<double(int)> draws(int iteration) {
  return [iteration](int k) { return train::sample_unit(42, 1, 0, iteration, k); };
}

std::vector<float> disc_mask(int H, int W, double cx, double cy, double r) {
  std::vector<float> m(static_cast<size_t>(H) * W, 0.f);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x)
      if (std::hypot(x - cx, y - cy) <= r) m[static_cast<size_t>(y) * W + x] = 1.f;
  return m;
}

TEST(LpipsPatches, CentresAreDistinctMaskPixelsAndWindowsStayInside) {
  const int H = 61, W = 75;
  const auto mask = disc_mask(H, W, 70, 30, 9);  // a disc cut by the right edge
  const train::LpipsPatchConfig c{4, 32, 1.0};
  for (int it = 0; it < 50; ++it) {
    const auto windows = train::draw_lpips_patches(mask, H, W, c, draws(it));
    ASSERT_EQ(windows.size(), 4u);
    std::set<std::pair<int, int>> distinct;
    for (const auto& w : windows) {
      EXPECT_EQ(w.size, 32);
      EXPECT_GE(w.x0, 0);
      EXPECT_GE(w.y0, 0);
      EXPECT_LE(w.x0 + w.size, W);
      EXPECT_LE(w.y0 + w.size, H);
      // Every window reaches the disc: its centre was a mask pixel, moved inward at most.
      bool covers = false;
      for (int y = w.y0; y < w.y0 + w.size && !covers; ++y)
        for (int x = w.x0; x < w.x0 + w.size && !covers; ++x) covers = mask[static_cast<size_t>(y) * W + x] > 0.5f;
      EXPECT_TRUE(covers) << "window at " << w.x0 << "," << w.y0;
      distinct.insert({w.x0, w.y0});
    }
    // Pressed against the corner, two distinct centres may clamp to one window; four never all do.
    EXPECT_GE(distinct.size(), 2u);
  }
  // The same draw gives the same windows: the hash, not a generator's state.
  const auto a = train::draw_lpips_patches(mask, H, W, c, draws(7)),
             b = train::draw_lpips_patches(mask, H, W, c, draws(7));
  for (size_t k = 0; k < a.size(); ++k) EXPECT_TRUE(a[k].x0 == b[k].x0 && a[k].y0 == b[k].y0);
}

TEST(LpipsPatches, CentredWindowsUnlessTheDrawSaysAnywhere) {
  const int H = 64, W = 64;
  const auto mask = disc_mask(H, W, 40, 40, 3);
  // in_mask 0: anywhere, so some windows miss the small disc; in_mask 1: none does.
  int missed = 0;
  for (int it = 0; it < 40; ++it)
    for (const auto& w : train::draw_lpips_patches(mask, H, W, {4, 16, 0.0}, draws(it))) {
      const bool covers = w.x0 <= 43 && w.x0 + 16 > 37 && w.y0 <= 43 && w.y0 + 16 > 37;
      missed += covers ? 0 : 1;
    }
  EXPECT_GT(missed, 20);
  // At 0.9 one draw in ten, on average, goes anywhere: seen over 200 draws, most are centred.
  int centred = 0;
  for (int it = 0; it < 200; ++it) {
    bool all = true;
    for (const auto& w : train::draw_lpips_patches(mask, H, W, {4, 16, 0.9}, draws(it)))
      all = all && w.x0 <= 43 && w.x0 + 16 > 37 && w.y0 <= 43 && w.y0 + 16 > 37;
    centred += all ? 1 : 0;
  }
  EXPECT_GT(centred, 160);
  EXPECT_LT(centred, 200);
}

TEST(LpipsPatches, TinyEmptyAndSmallFrames) {
  // Two mask pixels, four windows asked: one window per pixel.
  std::vector<float> two(40 * 40, 0.f);
  two[5 * 40 + 5] = two[30 * 40 + 33] = 1.f;
  EXPECT_EQ(train::draw_lpips_patches(two, 40, 40, {4, 16, 1.0}, draws(0)).size(), 2u);
  // An empty mask: no window at all, whatever the draw.
  const std::vector<float> none(40 * 40, 0.f);
  for (double in_mask : {0.0, 1.0})
    EXPECT_TRUE(train::draw_lpips_patches(none, 40, 40, {4, 16, in_mask}, draws(0)).empty());
  // A frame narrower than the window: the window is the frame's height and width, whichever is less.
  const std::vector<float> full(12 * 20, 1.f);
  for (const auto& w : train::draw_lpips_patches(full, 12, 20, {3, 128, 1.0}, draws(1))) {
    EXPECT_EQ(w.size, 12);
    EXPECT_EQ(w.y0, 0);
    EXPECT_LE(w.x0 + 12, 20);
  }
  // No windows asked: none drawn.
  EXPECT_TRUE(train::draw_lpips_patches(full, 12, 20, {0, 16, 1.0}, draws(1)).empty());
  // One-pixel frame.
  const auto one = train::draw_lpips_patches({1.f}, 1, 1, {2, 16, 1.0}, draws(2));
  ASSERT_EQ(one.size(), 1u);
  EXPECT_EQ(one[0].size, 1);
}

TEST(LpipsPatches, BadArgumentsAndSettingsAreRefusedByName) {
  EXPECT_THROW(train::draw_lpips_patches(std::vector<float>(10, 1.f), 3, 4, {1, 16, 1.0}, draws(0)),
               std::invalid_argument);
  EXPECT_THROW(train::draw_lpips_patches(std::vector<float>(12, 1.f), 3, 4, {-1, 16, 1.0}, draws(0)),
               std::invalid_argument);
  for (auto [json, field] : {std::pair{R"({"single": {"lpips": {"patches": -1}}})", "'single.lpips.patches'"},
                             {R"({"single": {"lpips": {"patches": 65}}})", "'single.lpips.patches'"},
                             {R"({"joint": {"lpips": {"patch_size": 8}}})", "'joint.lpips.patch_size'"},
                             {R"({"joint": {"lpips": {"in_mask": 1.5}}})", "'joint.lpips.in_mask'"}}) {
    try {
      train::config_from_json(nlohmann::json::parse(json), "test.json");
      ADD_FAILURE() << json << " accepted";
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find(field), std::string::npos) << e.what();
    }
  }
  // The profiles: the released code's four windows of 128 in paper, four of 64 in fast.
  EXPECT_EQ(train::profile_config("paper").single.lpips.patches, 4);
  EXPECT_EQ(train::profile_config("paper").joint.lpips.patch_size, 128);
  EXPECT_EQ(train::profile_config("fast").single.lpips.patch_size, 64);
}

// ImageTerms with LPIPS alone (every other weight 0) on a random render and frame: the device value and
// gradient against the double reference, the mean over the drawn windows of LPIPS of the composites.
class LpipsWindowTerms : public ClTest {
 protected:
  static rn::VggConfig reduced() {
    rn::VggConfig c;
    c.blocks = {{4, 4}, {6, 6}, {8, 8, 8}, {8, 8, 8}, {8, 8, 8}};
    return c;
  }
};

double reference_lpips(const rn::LpipsWeights& wt, const std::vector<double>& color, const std::vector<double>& target,
                       const std::vector<double>& mask, const std::vector<double>& bg, int H, int W,
                       const std::vector<ops::PatchWindow>& windows) {
  const auto comp = ref::mask_composite(color, mask, 3, bg);
  double sum = 0;
  for (const auto& w : windows)
    sum += rn::lpips_forward(wt, ref::image_patch(comp, 3, H, W, w.x0, w.y0, w.size),
                             ref::image_patch(target, 3, H, W, w.x0, w.y0, w.size), w.size, w.size);
  return sum / static_cast<double>(windows.size());
}

TEST_F(LpipsWindowTerms, MatchesTheReferenceAndFiniteDifferences) {
  const int H = 37, W = 45;  // neither a multiple of 16
  const size_t P = static_cast<size_t>(H) * W;
  const rn::LpipsWeights wt = rn::random_lpips_weights(reduced(), 5);
  auto color = uniform_vector<double>(3, 3 * P, 0.0, 1.0), frame = uniform_vector<double>(4, 3 * P, 0.0, 1.0);
  for (auto* v : {&color, &frame})
    for (double& x : *v) x = static_cast<float>(x);
  const auto mask_f = disc_mask(H, W, 22, 18, 12);
  const std::vector<double> mask(mask_f.begin(), mask_f.end());
  const std::vector<double> bg = {0.25, 0.5, 0.75};
  // The target as TargetImages uploads it: the frame inside the mask, the background outside.
  const auto target = ref::mask_composite(frame, mask, 3, bg);

  train::ImageComparison cmp;
  cmp.background = "random";
  cmp.loss_normalization = "mask";
  cmp.weights = {};
  cmp.weights.ssim = cmp.weights.mask_in = cmp.weights.mask_background = 0;
  cmp.weights.vgg = 1.5;
  cmp.lpips = {3, 20, 1.0};
  train::ImageTerms terms(ctx_, queue_, cmp, &wt);
  auto up = [&](const std::vector<double>& v) {
    const std::vector<float> f(v.begin(), v.end());
    return ocl::DeviceBuffer<float>(ctx_, queue_, f);
  };
  train::DeviceTargets targets;
  std::vector<double> gt(3 * P);
  for (size_t i = 0; i < gt.size(); ++i) gt[i] = frame[i] * mask[i % P];
  targets.gt = up(gt);
  targets.mask = up(mask);
  targets.union_mask = up(mask);
  targets.composite = up(target);
  targets.host_mask = mask_f;
  for (double m : mask) targets.mask_area += m, targets.background_area += 1 - m;

  ops::RasterFrame rf;
  rf.width = W, rf.height = H, rf.channels = 3;
  rf.color = up(color);
  rf.alpha = up(std::vector<double>(P, 1.0));
  const std::array<float, 3> b{0.25f, 0.5f, 0.75f};
  // Draw until two windows overlap, so the sum of their gradients is exercised too.
  std::optional<std::vector<ops::PatchWindow>> windows;
  for (int it = 0; it < 100; ++it) {
    windows = terms.lpips_windows(targets, 42, 1, 0, it, 0, H, W);
    ASSERT_TRUE(windows && windows->size() == 3u);
    const auto& w = *windows;
    if (std::abs(w[0].x0 - w[1].x0) < 10 && std::abs(w[0].y0 - w[1].y0) < 10) break;
  }
  ocl::DeviceBuffer<float> v_color = up(std::vector<double>(3 * P, 0.0)), v_alpha = up(std::vector<double>(P, 0.0));
  const auto got = terms.evaluate(queue_, rf, targets, b, windows, H, W, v_color, v_alpha);
  const double want = reference_lpips(wt, color, target, mask, bg, H, W, *windows);
  EXPECT_NEAR(got.vgg, want, ref::tol::kLpipsValue.rtol * want + ref::tol::kLpipsValue.atol);

  // Reference gradient: each window's LPIPS gradient, through the crop's and the composite's adjoints.
  std::vector<double> v_comp(3 * P, 0.0);
  const auto comp = ref::mask_composite(color, mask, 3, bg);
  for (const auto& w : *windows) {
    const auto g = rn::lpips_backward(wt, ref::image_patch(comp, 3, H, W, w.x0, w.y0, w.size),
                                      ref::image_patch(target, 3, H, W, w.x0, w.y0, w.size), w.size, w.size,
                                      1.5 / static_cast<double>(windows->size()));
    ref::image_patch_add(g, 3, H, W, w.x0, w.y0, w.size, v_comp);
  }
  std::vector<double> want_grad(3 * P);
  for (size_t i = 0; i < want_grad.size(); ++i) want_grad[i] = mask[i % P] * v_comp[i];
  const auto dev = v_color.read(queue_);
  double gmax = 0;
  for (double g : want_grad) gmax = std::max(gmax, std::abs(g));
  ASSERT_GT(gmax, 0);
  for (size_t i = 0; i < dev.size(); ++i)
    ASSERT_NEAR(dev[i], want_grad[i],
                ref::tol::kLpipsGrad.atol_rel * gmax + ref::tol::kLpipsGrad.rtol * std::abs(want_grad[i]))
        << "v_color[" << i << "]";

  // The reference against central differences, at pixels in both overlapping windows, in one, in none.
  auto in_window = [&](int x, int y, const ops::PatchWindow& w) {
    return x >= w.x0 && x < w.x0 + w.size && y >= w.y0 && y < w.y0 + w.size;
  };
  std::vector<size_t> probe;
  for (int y = 0; y < H && probe.size() < 12; y += 3)
    for (int x = 0; x < W && probe.size() < 12; x += 4) {
      const size_t p = static_cast<size_t>(y) * W + x;
      const int n = in_window(x, y, (*windows)[0]) + in_window(x, y, (*windows)[1]) + in_window(x, y, (*windows)[2]);
      if (mask[p] > 0.5 && (n >= 2 || probe.size() % 3 == 0)) probe.push_back(p);
    }
  int shared = 0;
  for (size_t p : probe) {
    const int x = static_cast<int>(p % W), y = static_cast<int>(p / W);
    shared += in_window(x, y, (*windows)[0]) + in_window(x, y, (*windows)[1]) + in_window(x, y, (*windows)[2]) >= 2;
  }
  ASSERT_GE(shared, 3) << "the probes must include pixels that two windows share";
  probe.push_back(0);  // outside the mask: zero
  for (size_t p : probe)
    for (int c = 0; c < 3; ++c) {
      const size_t i = c * P + p;
      const double fd = central_difference(
          [&] { return 1.5 * reference_lpips(wt, color, target, mask, bg, H, W, *windows); }, color[i], 1e-6);
      EXPECT_NEAR(want_grad[i], fd, 1e-7 + 1e-4 * std::abs(fd)) << "pixel " << p << " channel " << c;
    }
}

}  // namespace
}  // namespace handsplat::test
