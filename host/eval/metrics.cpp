// Nearest neighbours over a nanoflann KD-tree, HOLD's Chamfer distances and F-scores, seeded sampling.
// Partners: include/handsplat/eval/metrics.hpp, tests/eval/test_metrics.cpp.
#include "handsplat/eval/metrics.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <nanoflann.hpp>
#include <numeric>
#include <stdexcept>

namespace handsplat::eval {

namespace {

// nanoflann's dataset adaptor over the row-major [n, 3] storage of a PointSet.
struct RowAdaptor {
  const PointSet* points = nullptr;
  size_t kdtree_get_point_count() const { return static_cast<size_t>(points->rows()); }
  double kdtree_get_pt(size_t i, size_t d) const {
    return (*points)(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(d));
  }
  template <class Box>
  bool kdtree_get_bbox(Box&) const {
    return false;
  }
};

using Tree =
    nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<double, RowAdaptor>, RowAdaptor, 3, uint32_t>;

// nanoflann's default leaf size.
constexpr size_t kLeafSize = 10;

double mean(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x;
  return s / static_cast<double>(v.size());
}

void check_distances(const ChamferDistances& d) {
  if (d.gt_to_pred.empty() || d.pred_to_gt.empty())
    throw std::runtime_error(fmt::format("Chamfer distances: {} truth and {} predicted distances, expected both > 0",
                                         d.gt_to_pred.size(), d.pred_to_gt.size()));
}

uint64_t splitmix64(uint64_t& state) {
  uint64_t z = (state += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

// Uniform in [0, n) by rejection, so no modulo bias.
uint64_t uniform_below(uint64_t& state, uint64_t n) {
  const uint64_t limit = UINT64_MAX - UINT64_MAX % n;
  uint64_t r;
  do r = splitmix64(state);
  while (r >= limit);
  return r % n;
}

}  // namespace

void check_points(const PointSet& points, const std::string& what) {
  if (points.rows() == 0) throw std::runtime_error(fmt::format("{} is empty (0 points), expected at least 1", what));
  for (Eigen::Index i = 0; i < points.rows(); ++i)
    if (!points.row(i).allFinite())
      throw std::runtime_error(fmt::format("{}: point {} is ({}, {}, {}), expected finite coordinates", what, i,
                                           points(i, 0), points(i, 1), points(i, 2)));
}

struct NearestNeighbours::Impl {
  PointSet points;
  RowAdaptor adaptor;
  std::unique_ptr<Tree> tree;
};

NearestNeighbours::NearestNeighbours(PointSet points, const std::string& what) : impl_(std::make_unique<Impl>()) {
  check_points(points, what);
  if (points.rows() > static_cast<Eigen::Index>(UINT32_MAX))
    throw std::runtime_error(fmt::format("{} has {} points, more than a KD-tree index holds", what, points.rows()));
  impl_->points = std::move(points);
  impl_->adaptor.points = &impl_->points;
  impl_->tree = std::make_unique<Tree>(3, impl_->adaptor, nanoflann::KDTreeSingleIndexAdaptorParams(kLeafSize));
}

NearestNeighbours::~NearestNeighbours() = default;
NearestNeighbours::NearestNeighbours(NearestNeighbours&&) noexcept = default;
NearestNeighbours& NearestNeighbours::operator=(NearestNeighbours&&) noexcept = default;

size_t NearestNeighbours::size() const { return static_cast<size_t>(impl_->points.rows()); }
const PointSet& NearestNeighbours::points() const { return impl_->points; }

std::pair<uint32_t, double> NearestNeighbours::nearest(const Eigen::Vector3d& q) const {
  uint32_t index = 0;
  double dist_sq = 0;
  const double query[3] = {q.x(), q.y(), q.z()};
  impl_->tree->knnSearch(query, 1, &index, &dist_sq);
  return {index, dist_sq};
}

std::vector<double> NearestNeighbours::distances(const PointSet& queries, const Eigen::Vector3d& offset,
                                                 std::vector<uint32_t>* indices) const {
  std::vector<double> out(static_cast<size_t>(queries.rows()));
  if (indices) indices->resize(out.size());
  for (Eigen::Index i = 0; i < queries.rows(); ++i) {
    const auto [index, dist_sq] = nearest(queries.row(i).transpose() + offset);
    out[static_cast<size_t>(i)] = std::sqrt(dist_sq);
    if (indices) (*indices)[static_cast<size_t>(i)] = index;
  }
  return out;
}

ChamferDistances chamfer_distances(const PointSet& pred, const PointSet& gt) {
  return chamfer_distances(NearestNeighbours(pred, "prediction"), NearestNeighbours(gt, "truth"));
}

ChamferDistances chamfer_distances(const NearestNeighbours& pred, const NearestNeighbours& gt,
                                   const Eigen::Vector3d& pred_offset) {
  ChamferDistances d;
  // d1: truth points against the shifted prediction, i.e. ‖G_j − (P_i + o)‖ = ‖(G_j − o) − P_i‖.
  d.gt_to_pred = pred.distances(gt.points(), -pred_offset);
  d.pred_to_gt = gt.distances(pred.points(), pred_offset);
  return d;
}

double chamfer_squared(const ChamferDistances& d) {
  check_distances(d);
  auto mean_sq = [](const std::vector<double>& v) {
    double s = 0;
    for (double x : v) s += x * x;
    return s / static_cast<double>(v.size());
  };
  return mean_sq(d.gt_to_pred) + mean_sq(d.pred_to_gt);
}

double chamfer_plain(const ChamferDistances& d) {
  check_distances(d);
  return mean(d.gt_to_pred) + mean(d.pred_to_gt);
}

double f_score(const ChamferDistances& d, double tau) {
  check_distances(d);
  if (!(tau > 0) || !std::isfinite(tau))
    throw std::runtime_error(fmt::format("F-score threshold is {}, expected a finite value > 0", tau));
  auto below = [tau](const std::vector<double>& v) {
    const auto n = std::count_if(v.begin(), v.end(), [tau](double x) { return x < tau; });
    return static_cast<double>(n) / static_cast<double>(v.size());
  };
  const double p1 = below(d.gt_to_pred);
  const double p2 = below(d.pred_to_gt);
  return 2 * p1 * p2 / (p1 + p2 + 1e-7);
}

PointSet sample_points(const PointSet& points, size_t max_count, uint64_t seed) {
  const auto n = static_cast<size_t>(points.rows());
  if (n <= max_count) return points;
  // Partial Fisher-Yates: the first max_count slots become a uniform sample without replacement.
  std::vector<uint32_t> order(n);
  std::iota(order.begin(), order.end(), 0u);
  uint64_t state = seed;
  for (size_t i = 0; i < max_count; ++i) std::swap(order[i], order[i + uniform_below(state, n - i)]);
  order.resize(max_count);
  std::sort(order.begin(), order.end());
  PointSet out(static_cast<Eigen::Index>(max_count), 3);
  for (size_t i = 0; i < max_count; ++i) out.row(static_cast<Eigen::Index>(i)) = points.row(order[i]);
  return out;
}

}  // namespace handsplat::eval
