// Host side of L_LBS and its target builder (nanoflann k-d tree over the hand template).
// Partners: kernels/loss/lbs_loss.cl, include/handsplat/ops/loss/lbs_loss.hpp.
#include "handsplat/ops/loss/lbs_loss.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <nanoflann.hpp>
#include <stdexcept>

namespace handsplat::ops {
namespace {

constexpr size_t kGroup = 64;
constexpr int kJoints = 16;

// nanoflann's dataset adaptor over the template's row-major [V, 3] vertices.
struct TemplateCloud {
  const models::RowMatrix<3>& v;
  size_t kdtree_get_point_count() const { return static_cast<size_t>(v.rows()); }
  double kdtree_get_pt(size_t i, size_t d) const {
    return v(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(d));
  }
  template <class B>
  bool kdtree_get_bbox(B&) const {
    return false;
  }
};
using TemplateTree = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<double, TemplateCloud>,
                                                         TemplateCloud, 3, unsigned>;

}  // namespace

LbsLoss::LbsLoss(ocl::Context& ctx) : ctx_(ctx), sum_(ctx), loss_(ctx.program("loss/lbs_loss.cl"), "lbs_loss") {}

double LbsLoss::forward_backward(ocl::Queue& q, const ocl::DeviceBuffer<float>& weights,
                                 const ocl::DeviceBuffer<float>& targets, size_t n, float weight,
                                 ocl::DeviceBuffer<float>& grad) {
  auto need = [&](const ocl::DeviceBuffer<float>& b, const char* name) {
    if (b.size() != n * kJoints)
      throw std::invalid_argument(
          fmt::format("LbsLoss: {} has {} floats, expected n*16 = {}", name, b.size(), n * kJoints));
  };
  need(weights, "weights");
  need(targets, "targets");
  need(grad, "grad");
  if (n == 0) return 0.0;
  sq_.resize(ctx_, n);
  const double inv = 1.0 / (static_cast<double>(n) * kJoints);
  loss_.args(static_cast<cl_uint>(n), static_cast<float>(weight * inv), weights.get(), targets.get(), sq_.get(),
             grad.get());
  q.launch(loss_, cl::NDRange(ocl::round_up(n, kGroup)), cl::NDRange(kGroup));
  return sum_.sum(q, sq_, 0, n) * inv;
}

LbsTargetOptions released_lbs_target_options() {
  LbsTargetOptions o;
  o.k = 6;
  o.similarity_l1 = 0.02 * std::log(1.0 / 0.9);
  o.distance_weighted = true;
  return o;
}

std::vector<float> lbs_targets(const models::HandModelData& hand, const std::vector<float>& positions,
                               const LbsTargetOptions& options) {
  const auto V = static_cast<size_t>(hand.v_template.rows());
  if (V == 0) throw std::invalid_argument(fmt::format("lbs_targets: hand model '{}' has no vertices", hand.name));
  if (static_cast<size_t>(hand.weights.rows()) != V || hand.weights.cols() != kJoints)
    throw std::invalid_argument(fmt::format("lbs_targets: hand model '{}' weights are {}x{}, expected {}x16", hand.name,
                                            hand.weights.rows(), hand.weights.cols(), V));
  if (positions.size() % 3 != 0)
    throw std::invalid_argument(
        fmt::format("lbs_targets: positions has {} floats, expected a multiple of 3", positions.size()));
  if (options.k < 1) throw std::invalid_argument(fmt::format("LbsTargetOptions.k is {}, expected >= 1", options.k));
  const size_t n = positions.size() / 3, k = std::min<size_t>(static_cast<size_t>(options.k), V);
  TemplateCloud cloud{hand.v_template};
  TemplateTree tree(3, cloud, nanoflann::KDTreeSingleIndexAdaptorParams(10));
  tree.buildIndex();
  std::vector<float> out(n * kJoints);
  std::vector<unsigned> idx(k);
  std::vector<double> dist(k);
  for (size_t i = 0; i < n; ++i) {
    const double p[3] = {positions[i * 3], positions[i * 3 + 1], positions[i * 3 + 2]};
    if (!std::isfinite(p[0]) || !std::isfinite(p[1]) || !std::isfinite(p[2]))
      throw std::invalid_argument(fmt::format("lbs_targets: position {} is not finite", i));
    const size_t found = tree.knnSearch(p, k, idx.data(), dist.data());  // sorted nearest first
    const auto w0 = hand.weights.row(static_cast<Eigen::Index>(idx[0]));
    Eigen::Matrix<double, 1, kJoints> acc = Eigen::Matrix<double, 1, kJoints>::Zero();
    double used = 0;
    for (size_t j = 0; j < found; ++j) {
      const auto wj = hand.weights.row(static_cast<Eigen::Index>(idx[j]));
      if ((wj - w0).lpNorm<1>() <= options.similarity_l1) {
        const double a = options.distance_weighted ? std::exp(-dist[j]) : 1.0;  // nanoflann: squared distances
        acc += a * wj;
        used += a;
      }
    }
    acc /= used;  // used > 0: the nearest vertex always qualifies
    for (int c = 0; c < kJoints; ++c) out[i * kJoints + c] = static_cast<float>(acc[c]);
  }
  return out;
}

}  // namespace handsplat::ops
