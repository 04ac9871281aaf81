// 3DGS adaptive density control for the object agent in stage 1 (single.densify.*; docs/training.md,
// "Explicit Gaussians and densification"): the view-space (projected centre) gradient norm accumulated
// per Gaussian, and every `every` iterations between `from` and `until` the small Gaussians above the
// threshold cloned, the large ones split in two children drawn inside them, the transparent ones
// pruned, never past the cap; every per-Gaussian tensor and its Adam moments follow the same rows.
// The selection and the row arithmetic are plain host functions (tested without a device); Densifier
// applies them to an AgentModel and its optimisers. Partners: host/train/densify.cpp,
// tests/train/test_densify.cpp, host/train/single_stage.cpp (the caller).
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "handsplat/io/tensor_archive.hpp"
#include "handsplat/ops/agent/agent.hpp"
#include "handsplat/ops/optim/adam.hpp"
#include "handsplat/ops/raster/rasterizer.hpp"
#include "handsplat/train/agent_model.hpp"
#include "handsplat/train/config.hpp"

namespace handsplat::train {

// Per Gaussian: Σ over the iterations it was visible of ‖dL/d(projected centre)‖ in NDC units (the
// pixel gradient times (W/2, H/2), the scale 3DGS's threshold is set in), and how many they were.
struct DensifyStats {
  std::vector<double> grad_sum;  // [n]
  std::vector<int64_t> visible;  // [n]

  void reset(size_t n);
  size_t size() const { return grad_sum.size(); }
};

// Adds one backward pass: summed [n, partials] the rasterizer's per-Gaussian partials (dL/du, dL/dv at
// HANDSPLAT_PARTIAL_U/V, pixels), touched [n] its tiles per Gaussian (0: culled, not counted).
// Throws std::invalid_argument on sizes that do not match stats.
void accumulate_view_gradients(DensifyStats& stats, const std::vector<float>& summed, size_t partials,
                               const std::vector<cl_uint>& touched, int width, int height);

struct DensifyOptions {
  double grad_threshold = 2e-4;  // mean accumulated NDC gradient norm that selects a Gaussian
  double percent_dense = 0.01;   // clone when its largest scale <= percent_dense · extent, else split
  double extent = 1.0;           // the object's size (canonical units): half its initial box diagonal
  double min_opacity = 0.005;    // prune below this opacity
  size_t max_count = 200000;     // never more Gaussians than this after a pass
};

enum class RowOrigin : uint8_t { kKept, kClone, kSplit };

// The rows after a pass: source[i] is the row of the old set that row i comes from. Order: the kept
// rows in their old order (split parents and pruned rows left out), then the clones, then two
// children per split parent.
struct DensifyPlan {
  std::vector<int> source;
  std::vector<RowOrigin> origin;
  size_t cloned = 0, split = 0, pruned = 0;

  size_t size() const { return source.size(); }
};

// Selects on the old rows: prune opacity < min_opacity; of the rest, those whose mean gradient
// (grad_sum / visible, 0 when never visible) >= grad_threshold are cloned (max_scale <= percent_dense ·
// extent) or split (larger), the largest gradients first (ties: lower index), while the count stays
// <= max_count (a clone or a split adds one row). At least one row survives (the most opaque) when
// every row would be pruned. max_scale [n] is each Gaussian's largest canonical scale, opacity [n].
// Throws std::invalid_argument on mismatched sizes, an empty set, max_count < 1 or a non-finite value.
DensifyPlan plan_densify(const DensifyStats& stats, const std::vector<float>& max_scale,
                         const std::vector<float>& opacity, const DensifyOptions& options);

// The rows of a plan: clones copy their source; split children are drawn from N(μ, R diag(s)²Rᵀ) of
// their parent (s = s0 exp(ℓ)), with ℓ lowered by log(1.6) (3DGS: scale / (0.8 · 2)), rotation, base
// scale and opacity copied. Draws are a counter-based hash of (seed, iteration, child, axis), so the
// same inputs give the same bits in any run. Throws std::invalid_argument on a plan that does not fit.
ops::GaussianRows apply_plan(const ops::GaussianRows& rows, const DensifyPlan& plan, uint64_t seed, int iteration);

// A per-Gaussian tensor [n, width] (Adam moments) gathered by the plan: kept rows carry theirs, new
// rows (clones, children) are zero, as 3DGS's cat_tensors_to_optimizer starts them.
std::vector<float> gather_rows(const std::vector<float>& values, size_t width, const DensifyPlan& plan);

// The learning rates of the explicit tensors (rotations, log_scales, opacity_logits) from the config.
void set_explicit_rates(const std::vector<NamedTensor>& tensors, std::vector<std::unique_ptr<ops::Adam>>& adams,
                        const SingleStageConfig& config);
// Each per-Gaussian tensor's optimiser rebuilt at the tensor's current size when it differs (after a
// checkpoint changed the count), rates kept; the caller restores the moments.
void resize_adams(ocl::Context& ctx, const std::vector<NamedTensor>& tensors,
                  std::vector<std::unique_ptr<ops::Adam>>& adams);

// The object's size for percent_dense: half the diagonal of its initial centres' box (canonical units).
double densify_extent(const AgentSpec& spec);

// Stage 1's densification of one explicit object agent.
class Densifier {
 public:
  Densifier(const DensifyConfig& config, uint64_t seed, double extent, size_t count);

  // Accumulates iteration `it`'s view-space gradients of the frame last rendered (until `until`).
  void accumulate(ocl::Queue& q, const ops::RasterFrame& frame, size_t count, int it);
  // Whether the pass runs after iteration `it` (the 3DGS schedule on it + 1).
  bool due(int it) const;
  // The pass: selects, rewrites the model's rows and every per-Gaussian tensor's Adam moments, and
  // resets the statistics. Returns the plan (its counts for the log).
  DensifyPlan run(ocl::Context& ctx, ocl::Queue& q, AgentModel& model, const std::vector<NamedTensor>& tensors,
                  std::vector<std::unique_ptr<ops::Adam>>& adams, int it);

  void save(io::TensorArchive& archive, const std::string& prefix) const;
  void load(const io::TensorArchive& archive, const std::string& prefix, size_t count);
  const DensifyStats& stats() const { return stats_; }

 private:
  DensifyConfig config_;
  uint64_t seed_;
  double extent_;
  DensifyStats stats_;
};

}  // namespace handsplat::train
