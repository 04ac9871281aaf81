// The object's 3DGS densification (include/handsplat/train/densify.hpp): the clone/split/prune
// selection and its cap, the rows of a plan (split children inside their parent, shrunk; draws from the
// seed), the Adam moments following the rows, degenerate inputs refused by name, and on the device the
// whole pass on an explicit AgentModel with its optimisers and a checkpoint round trip at the new count.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <limits>
#include <random>

#include "handsplat/ops/raster/composite_layout.h"
#include "handsplat/train/densify.hpp"
#include "support/cl_fixture.hpp"
#include "support/error_of.hpp"

namespace handsplat::test {
namespace {

using train::DensifyOptions;
using train::DensifyPlan;
using train::DensifyStats;
using train::RowOrigin;

DensifyStats stats_of(const std::vector<double>& mean_grad, int visits = 4) {
  DensifyStats s;
  s.reset(mean_grad.size());
  for (size_t g = 0; g < mean_grad.size(); ++g) {
    s.grad_sum[g] = mean_grad[g] * visits;
    s.visible[g] = mean_grad[g] < 0 ? 0 : visits;
    if (mean_grad[g] < 0) s.grad_sum[g] = 0;
  }
  return s;
}

DensifyOptions options(size_t cap = 1000) {
  DensifyOptions o;
  o.grad_threshold = 1e-3;
  o.percent_dense = 0.1;
  o.extent = 1.0;  // clone at max scale <= 0.1
  o.min_opacity = 0.05;
  o.max_count = cap;
  return o;
}

ops::GaussianRows rows_of(size_t n, unsigned seed = 3) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-1, 1);
  ops::GaussianRows r;
  r.count = n;
  for (size_t g = 0; g < n; ++g) {
    for (int a = 0; a < 3; ++a) r.means.push_back(u(rng));
    for (int a = 0; a < 4; ++a) r.quats.push_back(u(rng));
    r.scales.insert(r.scales.end(), {0.02f, 0.01f, 0.002f});
    r.log_scales.push_back(0.3f * u(rng));
    r.opacity_logits.push_back(2 * u(rng));
  }
  return r;
}

// Rows 0..5: small and hot (clone), large and hot (split), transparent and hot (prune), cold, never
// visible, small and just at the threshold (clone).
TEST(Densify, ClonesSmallSplitsLargePrunesTransparent) {
  const auto s = stats_of({5e-3, 4e-3, 9e-3, 1e-4, -1, 1e-3});
  const std::vector<float> scale = {0.05f, 0.5f, 0.05f, 0.5f, 0.5f, 0.099f},
                           opacity = {0.9f, 0.9f, 0.01f, 0.9f, 0.9f, 0.5f};
  const DensifyPlan p = train::plan_densify(s, scale, opacity, options());
  EXPECT_EQ(p.cloned, 2u);
  EXPECT_EQ(p.split, 1u);
  EXPECT_EQ(p.pruned, 1u);
  const std::vector<int> want_source = {0, 3, 4, 5, 0, 5, 1, 1};
  const std::vector<RowOrigin> want_origin = {RowOrigin::kKept,  RowOrigin::kKept,  RowOrigin::kKept,
                                              RowOrigin::kKept,  RowOrigin::kClone, RowOrigin::kClone,
                                              RowOrigin::kSplit, RowOrigin::kSplit};
  EXPECT_EQ(p.source, want_source);
  EXPECT_EQ(p.origin, want_origin);
}

TEST(Densify, CapTakesTheLargestGradientsFirst) {
  std::vector<double> g(100);
  for (size_t i = 0; i < g.size(); ++i) g[i] = 2e-3 + 1e-5 * static_cast<double>(i);  // all hot, rising
  const std::vector<float> scale(100, 0.05f), opacity(100, 0.9f);
  const DensifyPlan p = train::plan_densify(stats_of(g), scale, opacity, options(110));
  ASSERT_EQ(p.size(), 110u);
  EXPECT_EQ(p.cloned, 10u);
  for (size_t i = 100; i < 110; ++i) EXPECT_GE(p.source[i], 90) << "clone " << i << " of a cooler Gaussian";
  // At the cap nothing is added, and pruning still runs.
  auto op = opacity;
  op[7] = 0.f;
  const DensifyPlan full = train::plan_densify(stats_of(g), scale, op, options(99));
  EXPECT_EQ(full.size(), 99u);
  EXPECT_EQ(full.cloned + full.split, 0u);
  EXPECT_EQ(full.pruned, 1u);
}

TEST(Densify, OneGaussianAndEveryRowTransparent) {
  const DensifyPlan one = train::plan_densify(stats_of({1.0}), {0.5f}, {0.9f}, options());
  ASSERT_EQ(one.size(), 2u);
  EXPECT_EQ(one.split, 1u);
  EXPECT_EQ(one.origin[0], RowOrigin::kSplit);
  // All below min_opacity: the most opaque one stays, not an empty set.
  const DensifyPlan kept =
      train::plan_densify(stats_of({0, 0, 0}), {0.05f, 0.05f, 0.05f}, {0.01f, 0.03f, 0.02f}, options());
  ASSERT_EQ(kept.size(), 1u);
  EXPECT_EQ(kept.source[0], 1);
  EXPECT_EQ(kept.pruned, 2u);
}

TEST(Densify, RefusesEmptyMismatchedAndNonFiniteInputs) {
  EXPECT_NE(error_of([] { train::plan_densify(DensifyStats{}, {}, {}, options()); }).find("no Gaussians"),
            std::string::npos);
  EXPECT_NE(error_of([] {
              train::plan_densify(stats_of({0, 0}), {0.1f}, {0.5f, 0.5f}, options());
            }).find("scales"),
            std::string::npos);
  const float nan = std::nanf("");
  EXPECT_NE(error_of([&] { train::plan_densify(stats_of({0}), {nan}, {0.5f}, options()); }).find("max_scale"),
            std::string::npos);
  EXPECT_NE(error_of([&] { train::plan_densify(stats_of({0}), {0.1f}, {nan}, options()); }).find("opacity"),
            std::string::npos);
  auto s = stats_of({0});
  s.grad_sum[0] = std::numeric_limits<double>::infinity();
  EXPECT_NE(error_of([&] { train::plan_densify(s, {0.1f}, {0.5f}, options()); }).find("gradient"), std::string::npos);
  EXPECT_THROW(train::plan_densify(stats_of({0}), {0.1f}, {0.5f}, options(0)), std::invalid_argument);
  auto r = rows_of(2);
  r.means[4] = nan;
  const DensifyPlan p = train::plan_densify(stats_of({0, 0}), {0.05f, 0.05f}, {0.5f, 0.5f}, options());
  EXPECT_NE(error_of([&] { train::apply_plan(r, p, 1, 0); }).find("row value[4] is nan"), std::string::npos);
  r = rows_of(2);
  r.log_scales.pop_back();
  EXPECT_THROW(train::apply_plan(r, p, 1, 0), std::invalid_argument);
  EXPECT_THROW(train::gather_rows(std::vector<float>(7), 3, p), std::invalid_argument);
}

TEST(Densify, SplitChildrenLieInsideTheirParentAndShrink) {
  const size_t n = 64;
  const auto r = rows_of(n);
  std::vector<double> hot(n, 1.0);
  const std::vector<float> large(n, 1.f), opaque(n, 0.9f);
  const DensifyPlan p = train::plan_densify(stats_of(hot), large, opaque, options());
  ASSERT_EQ(p.split, n);
  const auto out = train::apply_plan(r, p, 7, 300);
  ASSERT_EQ(out.count, 2 * n);
  double sum_sq = 0;  // Σ of the children's Mahalanobis distances², ~ χ²(3) each
  for (size_t i = 0; i < out.count; ++i) {
    const size_t s = static_cast<size_t>(p.source[i]);
    EXPECT_FLOAT_EQ(out.log_scales[i], r.log_scales[s] - static_cast<float>(std::log(1.6))) << i;
    for (int a = 0; a < 4; ++a) EXPECT_EQ(out.quats[i * 4 + a], r.quats[s * 4 + a]);
    EXPECT_EQ(out.opacity_logits[i], r.opacity_logits[s]);
    Eigen::Quaterniond q(r.quats[s * 4], r.quats[s * 4 + 1], r.quats[s * 4 + 2], r.quats[s * 4 + 3]);
    q.normalize();
    Eigen::Vector3d d;
    for (int a = 0; a < 3; ++a) d[a] = out.means[i * 3 + a] - r.means[s * 3 + a];
    const Eigen::Vector3d local = q.toRotationMatrix().transpose() * d;
    double m2 = 0;
    for (int a = 0; a < 3; ++a) m2 += std::pow(local[a] / (r.scales[s * 3 + a] * std::exp(r.log_scales[s])), 2);
    EXPECT_LT(m2, 30.0) << "child " << i << " far outside its parent";
    sum_sq += m2;
  }
  EXPECT_NEAR(sum_sq / static_cast<double>(out.count), 3.0, 0.9);  // E χ²(3) = 3, 128 draws
  // The same seed and iteration give the same bits; another iteration other draws.
  EXPECT_EQ(train::apply_plan(r, p, 7, 300).means, out.means);
  EXPECT_NE(train::apply_plan(r, p, 7, 350).means, out.means);
}

TEST(Densify, MomentsFollowTheRows) {
  const auto s = stats_of({5e-3, 0, 4e-3, 0});
  const DensifyPlan p = train::plan_densify(s, {0.05f, 0.05f, 0.5f, 0.05f}, {0.9f, 0.01f, 0.9f, 0.9f}, options());
  // Rows: kept 0, 3; clone of 0; two children of 2. Row 1 pruned.
  const std::vector<float> m = {1, 1, 2, 2, 3, 3, 4, 4};  // [4, 2]
  const auto g = train::gather_rows(m, 2, p);
  EXPECT_EQ(g, (std::vector<float>{1, 1, 4, 4, 0, 0, 0, 0, 0, 0}));
}

TEST(Densify, AccumulatesNdcGradientNormsOfVisibleGaussians) {
  DensifyStats s;
  s.reset(2);
  const size_t P = HANDSPLAT_PARTIALS(3);
  std::vector<float> summed(2 * P, 0.f);
  summed[HANDSPLAT_PARTIAL_U] = 3e-4f;  // pixels
  summed[HANDSPLAT_PARTIAL_V] = 4e-4f;
  summed[P + HANDSPLAT_PARTIAL_U] = 1.f;
  for (int i = 0; i < 2; ++i) train::accumulate_view_gradients(s, summed, P, {5, 0}, 2, 2);  // W/2 = H/2 = 1
  EXPECT_NEAR(s.grad_sum[0], 2 * 5e-4, 1e-9);
  EXPECT_EQ(s.visible[0], 2);
  EXPECT_EQ(s.grad_sum[1], 0.0);  // culled: not counted
  EXPECT_EQ(s.visible[1], 0);
  train::accumulate_view_gradients(s, summed, P, {1, 0}, 256, 128);
  EXPECT_NEAR(s.grad_sum[0], 1e-3 + std::hypot(3e-4 * 128, 4e-4 * 64), 1e-7);
  EXPECT_THROW(train::accumulate_view_gradients(s, summed, P, {1}, 2, 2), std::invalid_argument);
}

// The whole pass on an explicit object AgentModel: rows, count, every per-Gaussian optimiser resized
// with its moments carried, the others untouched, and a checkpoint that brings back the new count.
class DensifyDevice : public ClTest {};

train::AgentSpec object_spec(size_t n) {
  train::AgentSpec s;
  s.which = io::Agent::kObject;
  const auto r = rows_of(n, 11);
  s.init.count = static_cast<int>(n);
  s.init.joints = 0;
  s.init.means = r.means;
  s.init.quats = r.quats;
  s.init.scales = r.scales;
  s.init.lo = {-1, -1, -1};
  s.init.hi = {1, 1, 1};
  s.config.resolution = 4;
  s.config.channels = 2;
  s.config.appearance = {3};
  s.config.explicit_gaussians = true;
  s.config.opacity = 0.9f;
  s.initial = {1, train::kObjectParams, {0, 0, 0, 0, 0, 0.5}};
  return s;
}

TEST_F(DensifyDevice, PassResizesRowsAndMomentsAndSurvivesACheckpoint) {
  const size_t n = 5;
  const auto spec = object_spec(n);
  train::AgentModel model(ctx_, queue_, spec);
  auto tensors = model.tensors();
  std::vector<std::unique_ptr<ops::Adam>> adams;
  for (size_t i = 0; i < tensors.size(); ++i) {
    const size_t size = tensors[i].param->size();
    adams.push_back(
        std::make_unique<ops::Adam>(ctx_, std::vector<ops::ParamGroup>{{tensors[i].name, 0, size, 1e-3f}}, size));
    std::vector<float> m(size), v(size);
    for (size_t k = 0; k < size; ++k) m[k] = static_cast<float>(k + 1), v[k] = static_cast<float>(2 * k + 1);
    adams[i]->restore(queue_, m, v, 17);
  }
  train::DensifyConfig dc;
  dc.every = 10;
  dc.until = 100;
  dc.grad_threshold = 1e-3;
  dc.percent_dense = 0.01;  // the extent is sqrt(3): clone at max scale <= 0.0173
  dc.min_opacity = 0.5;
  dc.max_gaussians = 100;
  train::Densifier d(dc, 1, train::densify_extent(spec), n);
  EXPECT_NEAR(train::densify_extent(spec), std::sqrt(3.0), 1e-6);
  EXPECT_FALSE(d.due(8));
  EXPECT_TRUE(d.due(9));
  EXPECT_FALSE(d.due(109));
  // Statistics through a checkpoint entry: rows 1 and 3 hot; row 3 larger (log scale up), row 4 pruned.
  io::TensorArchive a;
  a.put("object/densify/grad_sum", std::vector<double>{0, 1, 0, 1, 0});
  a.put("object/densify/visible", std::vector<int64_t>{1, 1, 1, 1, 1});
  d.load(a, "object/", n);
  auto rows = model.net.gaussian_rows(queue_);
  for (auto& l : rows.log_scales) l = -1.f;  // max scale 0.02 e^-1 = 0.0074: small
  rows.log_scales[3] = 1.f;                  // 0.054: large
  rows.opacity_logits[4] = -3.f;
  model.net.set_gaussians(queue_, rows);
  const auto plan = d.run(ctx_, queue_, model, tensors, adams, 9);
  EXPECT_EQ(plan.cloned, 1u);
  EXPECT_EQ(plan.split, 1u);
  EXPECT_EQ(plan.pruned, 1u);
  ASSERT_EQ(model.size(), 6u);  // 0 1 2 kept, clone of 1, two children of 3
  EXPECT_EQ(plan.source, (std::vector<int>{0, 1, 2, 1, 3, 3}));
  for (size_t i = 0; i < tensors.size(); ++i) {
    const auto m = adams[i]->first_moment().read(queue_);
    EXPECT_EQ(adams[i]->steps(), 17) << tensors[i].name;
    EXPECT_EQ(m.size(), tensors[i].param->size()) << tensors[i].name;
    const size_t w = tensors[i].row_width;
    if (w == 0) {
      EXPECT_EQ(m[0], 1.f) << tensors[i].name << " (not per Gaussian) changed";
      continue;
    }
    ASSERT_EQ(m.size(), 6 * w) << tensors[i].name;
    for (size_t k = 0; k < 3 * w; ++k) EXPECT_EQ(m[k], static_cast<float>(k + 1)) << tensors[i].name << " kept " << k;
    for (size_t k = 3 * w; k < 6 * w; ++k) EXPECT_EQ(m[k], 0.f) << tensors[i].name << " new " << k;
  }
  EXPECT_EQ(d.stats().size(), 6u);
  // A forward and backward at the new count, then the checkpoint into a model of the initial count.
  ops::DeviceGaussians g;
  model.net.forward(queue_, model.transforms(0), g);
  EXPECT_EQ(g.count, 6u);
  io::TensorArchive saved;
  model.save(queue_, saved);
  train::AgentModel back(ctx_, queue_, spec);
  back.load(queue_, saved);
  ASSERT_EQ(back.size(), 6u);
  const auto r1 = model.net.gaussian_rows(queue_), r2 = back.net.gaussian_rows(queue_);
  EXPECT_EQ(r1.means, r2.means);
  EXPECT_EQ(r1.quats, r2.quats);
  EXPECT_EQ(r1.scales, r2.scales);
  EXPECT_EQ(r1.log_scales, r2.log_scales);
  EXPECT_EQ(r1.opacity_logits, r2.opacity_logits);
  auto back_tensors = back.tensors();
  std::vector<std::unique_ptr<ops::Adam>> back_adams;
  for (const auto& t : back_tensors)
    back_adams.push_back(
        std::make_unique<ops::Adam>(ctx_, std::vector<ops::ParamGroup>{{t.name, 0, n * 3, 1e-3f}}, n * 3));
  train::resize_adams(ctx_, back_tensors, back_adams);
  for (size_t i = 0; i < back_tensors.size(); ++i)
    EXPECT_EQ(back_adams[i]->first_moment().size(), back_tensors[i].param->size()) << back_tensors[i].name;
  // Not explicit: no rows to give.
  auto plain = spec;
  plain.config.explicit_gaussians = false;
  train::AgentModel fixed(ctx_, queue_, plain);
  EXPECT_THROW(fixed.net.gaussian_rows(queue_), std::logic_error);
}

}  // namespace
}  // namespace handsplat::test
