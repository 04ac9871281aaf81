// 3DGS densification of the object (include/handsplat/train/densify.hpp): the selection of Kerbl et
// al. 2023 (densify_and_clone, densify_and_split, prune by opacity) as the released BIGS code runs it on
// the object (bigs/models/bigs_trimlp.py densify_and_prune_origin), with a cap that bounds the count
// after a pass rather than only gating it. Partners: tests/train/test_densify.cpp.
#include "handsplat/train/densify.hpp"

#include <fmt/format.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>

#include "handsplat/ops/raster/composite_layout.h"
#include "handsplat/train/run_state.hpp"

namespace handsplat::train {

namespace {

constexpr int kStageDensify = 11;     // the counter hash's stage id for split draws (frames use 1 and 2)
constexpr double kSplitShrink = 1.6;  // 3DGS: children's scale = parent's / (0.8 · N), N = 2

void finite_or_throw(const std::vector<float>& v, const char* what) {
  for (size_t i = 0; i < v.size(); ++i)
    if (!std::isfinite(v[i])) throw std::invalid_argument(fmt::format("densify: {}[{}] is {}", what, i, v[i]));
}

// One standard normal from two counter-hash uniforms (Box–Muller).
double normal_draw(uint64_t seed, int iteration, int slot) {
  const double u1 = std::max(sample_unit(seed, kStageDensify, 0, iteration, 2 * slot), 1e-300);
  const double u2 = sample_unit(seed, kStageDensify, 0, iteration, 2 * slot + 1);
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * M_PI * u2);
}

}  // namespace

void DensifyStats::reset(size_t n) {
  grad_sum.assign(n, 0.0);
  visible.assign(n, 0);
}

void accumulate_view_gradients(DensifyStats& stats, const std::vector<float>& summed, size_t partials,
                               const std::vector<cl_uint>& touched, int width, int height) {
  const size_t n = stats.size();
  if (stats.visible.size() != n || touched.size() < n || summed.size() < n * partials ||
      partials <= HANDSPLAT_PARTIAL_V)
    throw std::invalid_argument(fmt::format(
        "accumulate_view_gradients: {} Gaussians in the statistics, {} tile counts, {} partial floats ({} each)", n,
        touched.size(), summed.size(), partials));
  // NDC x = (2u + 1) / W − 1, so dL/dx_ndc = dL/du · W/2.
  const double sx = 0.5 * width, sy = 0.5 * height;
  for (size_t g = 0; g < n; ++g) {
    if (touched[g] == 0) continue;
    const double du = summed[g * partials + HANDSPLAT_PARTIAL_U] * sx;
    const double dv = summed[g * partials + HANDSPLAT_PARTIAL_V] * sy;
    stats.grad_sum[g] += std::sqrt(du * du + dv * dv);
    ++stats.visible[g];
  }
}

DensifyPlan plan_densify(const DensifyStats& stats, const std::vector<float>& max_scale,
                         const std::vector<float>& opacity, const DensifyOptions& o) {
  const size_t n = stats.size();
  if (n == 0) throw std::invalid_argument("plan_densify: no Gaussians");
  if (stats.visible.size() != n || max_scale.size() != n || opacity.size() != n)
    throw std::invalid_argument(
        fmt::format("plan_densify: {} statistics, {} visibility counts, {} scales, {} opacities", n,
                    stats.visible.size(), max_scale.size(), opacity.size()));
  if (o.max_count < 1) throw std::invalid_argument("plan_densify: max_count must be >= 1");
  if (!(std::isfinite(o.grad_threshold) && std::isfinite(o.percent_dense) && std::isfinite(o.extent) &&
        std::isfinite(o.min_opacity)))
    throw std::invalid_argument("plan_densify: a threshold is not finite");
  finite_or_throw(max_scale, "max_scale");
  finite_or_throw(opacity, "opacity");
  for (size_t g = 0; g < n; ++g)
    if (!std::isfinite(stats.grad_sum[g]))
      throw std::invalid_argument(fmt::format("plan_densify: gradient statistic [{}] is {}", g, stats.grad_sum[g]));

  std::vector<char> prune(n, 0);
  size_t pruned = 0;
  for (size_t g = 0; g < n; ++g)
    if (opacity[g] < o.min_opacity) prune[g] = 1, ++pruned;
  if (pruned == n) {  // keep the most opaque rather than nothing
    const size_t best = static_cast<size_t>(std::max_element(opacity.begin(), opacity.end()) - opacity.begin());
    prune[best] = 0;
    --pruned;
  }
  std::vector<double> mean(n, 0.0);
  std::vector<int> candidates;
  for (size_t g = 0; g < n; ++g) {
    if (prune[g] || stats.visible[g] == 0) continue;
    mean[g] = stats.grad_sum[g] / static_cast<double>(stats.visible[g]);
    if (mean[g] >= o.grad_threshold) candidates.push_back(static_cast<int>(g));
  }
  std::stable_sort(candidates.begin(), candidates.end(), [&](int a, int b) { return mean[a] > mean[b]; });
  const size_t survivors = n - pruned;
  size_t budget = o.max_count > survivors ? o.max_count - survivors : 0;
  std::vector<char> clone(n, 0), split(n, 0);
  for (int g : candidates) {
    if (budget == 0) break;
    (max_scale[g] <= o.percent_dense * o.extent ? clone : split)[g] = 1;
    --budget;
  }
  DensifyPlan plan;
  for (size_t g = 0; g < n; ++g)
    if (!prune[g] && !split[g]) {
      plan.source.push_back(static_cast<int>(g));
      plan.origin.push_back(RowOrigin::kKept);
    }
  for (size_t g = 0; g < n; ++g)
    if (clone[g]) {
      plan.source.push_back(static_cast<int>(g));
      plan.origin.push_back(RowOrigin::kClone);
      ++plan.cloned;
    }
  for (size_t g = 0; g < n; ++g)
    if (split[g]) {
      for (int c = 0; c < 2; ++c) {
        plan.source.push_back(static_cast<int>(g));
        plan.origin.push_back(RowOrigin::kSplit);
      }
      ++plan.split;
    }
  plan.pruned = pruned;
  return plan;
}

ops::GaussianRows apply_plan(const ops::GaussianRows& r, const DensifyPlan& plan, uint64_t seed, int iteration) {
  const size_t n = r.count;
  if (r.means.size() != n * 3 || r.quats.size() != n * 4 || r.scales.size() != n * 3 || r.log_scales.size() != n ||
      r.opacity_logits.size() != n)
    throw std::invalid_argument(fmt::format("apply_plan: the rows of {} Gaussians have inconsistent sizes", n));
  if (plan.origin.size() != plan.source.size()) throw std::invalid_argument("apply_plan: plan with mismatched arrays");
  for (int s : plan.source)
    if (s < 0 || static_cast<size_t>(s) >= n)
      throw std::invalid_argument(fmt::format("apply_plan: source row {} outside the {} Gaussians", s, n));
  for (const auto* v : {&r.means, &r.quats, &r.scales, &r.log_scales, &r.opacity_logits})
    finite_or_throw(*v, "row value");
  ops::GaussianRows out;
  out.count = plan.size();
  out.means.reserve(out.count * 3);
  int child = 0;
  for (size_t i = 0; i < plan.size(); ++i) {
    const size_t s = static_cast<size_t>(plan.source[i]);
    Eigen::Vector3d mu(r.means[s * 3], r.means[s * 3 + 1], r.means[s * 3 + 2]);
    float ls = r.log_scales[s];
    if (plan.origin[i] == RowOrigin::kSplit) {
      // x = μ + R (s ⊙ z), z ~ N(0, I): a point of the parent's Gaussian (3DGS densify_and_split).
      Eigen::Quaterniond q(r.quats[s * 4], r.quats[s * 4 + 1], r.quats[s * 4 + 2], r.quats[s * 4 + 3]);
      if (q.norm() > 0) q.normalize();
      const double e = std::exp(static_cast<double>(ls));
      Eigen::Vector3d z;
      for (int a = 0; a < 3; ++a) z[a] = normal_draw(seed, iteration, child * 3 + a) * r.scales[s * 3 + a] * e;
      mu += q.toRotationMatrix() * z;
      ls -= static_cast<float>(std::log(kSplitShrink));
      ++child;
    }
    for (int a = 0; a < 3; ++a) out.means.push_back(static_cast<float>(mu[a]));
    for (int a = 0; a < 4; ++a) out.quats.push_back(r.quats[s * 4 + a]);
    for (int a = 0; a < 3; ++a) out.scales.push_back(r.scales[s * 3 + a]);
    out.log_scales.push_back(ls);
    out.opacity_logits.push_back(r.opacity_logits[s]);
  }
  return out;
}

std::vector<float> gather_rows(const std::vector<float>& values, size_t width, const DensifyPlan& plan) {
  if (width == 0 || values.size() % width != 0)
    throw std::invalid_argument(fmt::format("gather_rows: {} floats are not rows of {}", values.size(), width));
  const size_t n = values.size() / width;
  std::vector<float> out(plan.size() * width, 0.f);
  for (size_t i = 0; i < plan.size(); ++i) {
    const size_t s = static_cast<size_t>(plan.source[i]);
    if (s >= n) throw std::invalid_argument(fmt::format("gather_rows: source row {} outside the {} rows", s, n));
    if (plan.origin[i] == RowOrigin::kKept)
      std::copy_n(values.begin() + static_cast<std::ptrdiff_t>(s * width), width,
                  out.begin() + static_cast<std::ptrdiff_t>(i * width));
  }
  return out;
}

void set_explicit_rates(const std::vector<NamedTensor>& tensors, std::vector<std::unique_ptr<ops::Adam>>& adams,
                        const SingleStageConfig& c) {
  for (size_t i = 0; i < tensors.size(); ++i) {
    const auto& name = tensors[i].name;
    if (name == "rotations") adams[i]->set_lr(name, static_cast<float>(c.lr_rotation));
    if (name == "log_scales") adams[i]->set_lr(name, static_cast<float>(c.lr_log_scale));
    if (name == "opacity_logits") adams[i]->set_lr(name, static_cast<float>(c.lr_opacity));
  }
}

void resize_adams(ocl::Context& ctx, const std::vector<NamedTensor>& tensors,
                  std::vector<std::unique_ptr<ops::Adam>>& adams) {
  for (size_t i = 0; i < tensors.size(); ++i) {
    const size_t size = tensors[i].param->size();
    if (adams[i]->first_moment().size() == size) continue;
    const auto& name = tensors[i].name;
    adams[i] =
        std::make_unique<ops::Adam>(ctx, std::vector<ops::ParamGroup>{{name, 0, size, adams[i]->lr(name)}}, size);
  }
}

double densify_extent(const AgentSpec& spec) {
  double d2 = 0;
  for (int a = 0; a < 3; ++a) d2 += std::pow(static_cast<double>(spec.init.hi[a]) - spec.init.lo[a], 2);
  return std::max(0.5 * std::sqrt(d2), 1e-6);
}

Densifier::Densifier(const DensifyConfig& config, uint64_t seed, double extent, size_t count)
    : config_(config), seed_(seed), extent_(extent) {
  stats_.reset(count);
}

void Densifier::accumulate(ocl::Queue& q, const ops::RasterFrame& frame, size_t count, int it) {
  if (config_.every <= 0 || it + 1 > config_.until) return;
  if (stats_.size() != count)
    throw std::logic_error(
        fmt::format("Densifier: statistics of {} Gaussians for a model of {}", stats_.size(), count));
  const size_t partials = HANDSPLAT_PARTIALS(static_cast<size_t>(frame.channels));
  accumulate_view_gradients(stats_, frame.summed.read(q), partials, frame.tiles_touched.read(q), frame.width,
                            frame.height);
}

bool Densifier::due(int it) const {
  const int k = it + 1;
  return config_.every > 0 && k > config_.from && k <= config_.until && k % config_.every == 0;
}

DensifyPlan Densifier::run(ocl::Context& ctx, ocl::Queue& q, AgentModel& model, const std::vector<NamedTensor>& tensors,
                           std::vector<std::unique_ptr<ops::Adam>>& adams, int it) {
  const ops::GaussianRows rows = model.net.gaussian_rows(q);
  std::vector<float> max_scale(rows.count), opacity(rows.count);
  for (size_t g = 0; g < rows.count; ++g) {
    const float e = std::exp(rows.log_scales[g]);
    max_scale[g] = e * std::max({rows.scales[g * 3], rows.scales[g * 3 + 1], rows.scales[g * 3 + 2]});
    opacity[g] = 1.f / (1.f + std::exp(-rows.opacity_logits[g]));
  }
  DensifyOptions o;
  o.grad_threshold = config_.grad_threshold;
  o.percent_dense = config_.percent_dense;
  o.extent = extent_;
  o.min_opacity = config_.min_opacity;
  o.max_count = static_cast<size_t>(config_.max_gaussians);
  const DensifyPlan plan = plan_densify(stats_, max_scale, opacity, o);
  // Moments first, read at the old count, then the rows.
  std::vector<std::pair<std::vector<float>, std::vector<float>>> moments(tensors.size());
  std::vector<size_t> widths(tensors.size(), 0);
  for (size_t i = 0; i < tensors.size(); ++i) {
    widths[i] = tensors[i].row_width;
    if (widths[i] == 0) continue;
    if (tensors[i].param->size() != rows.count * widths[i])
      throw std::logic_error(fmt::format("Densifier: tensor '{}' has {} floats, expected {} rows of {}",
                                         tensors[i].name, tensors[i].param->size(), rows.count, widths[i]));
    moments[i] = {gather_rows(adams[i]->first_moment().read(q), widths[i], plan),
                  gather_rows(adams[i]->second_moment().read(q), widths[i], plan)};
  }
  model.net.set_gaussians(q, apply_plan(rows, plan, seed_, it));
  for (size_t i = 0; i < tensors.size(); ++i) {
    if (widths[i] == 0) continue;
    const int steps = adams[i]->steps();
    const auto& name = tensors[i].name;
    const size_t size = plan.size() * widths[i];
    adams[i] =
        std::make_unique<ops::Adam>(ctx, std::vector<ops::ParamGroup>{{name, 0, size, adams[i]->lr(name)}}, size);
    adams[i]->restore(q, moments[i].first, moments[i].second, steps);
  }
  stats_.reset(plan.size());
  return plan;
}

void Densifier::save(io::TensorArchive& a, const std::string& prefix) const {
  a.put(prefix + "densify/grad_sum", stats_.grad_sum);
  a.put(prefix + "densify/visible", stats_.visible);
}

void Densifier::load(const io::TensorArchive& a, const std::string& prefix, size_t count) {
  stats_.grad_sum = a.doubles(prefix + "densify/grad_sum", count);
  stats_.visible = a.ints(prefix + "densify/visible", count);
}

}  // namespace handsplat::train
