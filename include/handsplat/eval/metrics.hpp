// The geometric core of the evaluation on plain point sets: KD-tree nearest neighbours (nanoflann),
// HOLD's Chamfer distances (squared and non-squared) and F-scores, and deterministic subsampling.
// Partners: host/eval/metrics.cpp, tests/eval/test_metrics.cpp, alignment.hpp, docs/evaluation.md.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace handsplat::eval {

// [n, 3] points, row-major so a row is one contiguous xyz (the layout nanoflann reads).
using PointSet = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;

// Throws std::runtime_error "<what> is empty" or "<what>: point i has a non-finite coordinate".
void check_points(const PointSet& points, const std::string& what);

// Exact nearest neighbours in one point set (a KD-tree over a private copy of the points).
class NearestNeighbours {
 public:
  // Throws (via check_points) on an empty set or a non-finite coordinate; `what` names the set.
  explicit NearestNeighbours(PointSet points, const std::string& what = "point set");
  ~NearestNeighbours();
  NearestNeighbours(NearestNeighbours&&) noexcept;
  NearestNeighbours& operator=(NearestNeighbours&&) noexcept;
  NearestNeighbours(const NearestNeighbours&) = delete;
  NearestNeighbours& operator=(const NearestNeighbours&) = delete;

  size_t size() const;
  const PointSet& points() const;

  // Row of the nearest point to q and the squared distance to it.
  std::pair<uint32_t, double> nearest(const Eigen::Vector3d& q) const;
  // For every row i of queries, ‖queries_i + offset − nearest‖ (not squared); the row indices of the
  // nearest points go to *indices when given. The offset lets one tree serve translated queries.
  std::vector<double> distances(const PointSet& queries, const Eigen::Vector3d& offset = Eigen::Vector3d::Zero(),
                                std::vector<uint32_t>* indices = nullptr) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// HOLD's two directed distance lists, in the unit of the inputs:
//   gt_to_pred[j] = d1[j] = min_i ‖G_j − P_i‖,   pred_to_gt[i] = d2[i] = min_j ‖P_i − G_j‖.
struct ChamferDistances {
  std::vector<double> gt_to_pred;  // d1, one per truth point
  std::vector<double> pred_to_gt;  // d2, one per predicted point
};

// Throws (naming "prediction" or "truth") on an empty set or a non-finite coordinate.
ChamferDistances chamfer_distances(const PointSet& pred, const PointSet& gt);
// The same with prebuilt trees; the prediction is compared after adding pred_offset to it, which is how
// hand-relative sets (object − wrist, different wrists) share the trees of one frame.
ChamferDistances chamfer_distances(const NearestNeighbours& pred, const NearestNeighbours& gt,
                                   const Eigen::Vector3d& pred_offset = Eigen::Vector3d::Zero());

// mean(d1²) + mean(d2²): HOLD's CD (cm² when the points are in cm).
double chamfer_squared(const ChamferDistances& d);
// mean(d1) + mean(d2): the non-squared variant of HOLD's public ARCTIC script (cm).
double chamfer_plain(const ChamferDistances& d);
// p1 = mean(d1 < tau), p2 = mean(d2 < tau) (strict), F = 2·p1·p2 / (p1 + p2 + 1e-7), a fraction in [0, 1].
double f_score(const ChamferDistances& d, double tau);

// At most max_count rows of points, chosen uniformly without replacement by a seeded generator of our
// own (splitmix64, so the choice is the same on every platform and standard library), kept in their
// original order. Returns all rows unchanged when there are not more than max_count.
PointSet sample_points(const PointSet& points, size_t max_count, uint64_t seed);

}  // namespace handsplat::eval
