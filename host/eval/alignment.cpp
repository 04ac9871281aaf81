// Bounding-box centring, Umeyama's similarity, and multi-start scaled ICP with gating.
// Partners: include/handsplat/eval/alignment.hpp, tests/eval/test_alignment.cpp.
#include "handsplat/eval/alignment.hpp"

#include <fmt/format.h>

#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace handsplat::eval {

PointSet Similarity::apply(const PointSet& points) const {
  PointSet out = (scale * (points * rotation.transpose())).rowwise() + translation.transpose();
  return out;
}

PointSet centre_bounding_box(const PointSet& points) {
  check_points(points, "point set to centre");
  const Eigen::RowVector3d centre = 0.5 * (points.colwise().minCoeff() + points.colwise().maxCoeff());
  PointSet out = points.rowwise() - centre;
  return out;
}

Similarity umeyama_similarity(const PointSet& src, const PointSet& dst) {
  if (src.rows() != dst.rows())
    throw std::runtime_error(fmt::format(
        "umeyama_similarity: {} source and {} destination points, expected equal counts", src.rows(), dst.rows()));
  if (src.rows() < 3)
    throw std::runtime_error(fmt::format("umeyama_similarity: {} point pairs, expected at least 3", src.rows()));
  const Eigen::Matrix4d t = Eigen::umeyama(src.transpose(), dst.transpose(), true);
  Similarity s;
  const Eigen::Matrix3d sr = t.topLeftCorner<3, 3>();
  // Eigen returns s·R in one block; det(s·R) = s³ with R proper, so the scale is the cube root.
  s.scale = std::cbrt(sr.determinant());
  s.rotation = s.scale > 0 ? Eigen::Matrix3d(sr / s.scale) : Eigen::Matrix3d::Identity();
  s.translation = t.topRightCorner<3, 1>();
  return s;
}

std::vector<Eigen::Matrix3d> cube_rotations() {
  std::vector<Eigen::Matrix3d> out;
  const std::array<std::array<int, 3>, 6> perms = {{{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}}};
  for (const auto& p : perms)
    for (int signs = 0; signs < 8; ++signs) {
      Eigen::Matrix3d r = Eigen::Matrix3d::Zero();
      for (int row = 0; row < 3; ++row) r(row, p[row]) = (signs >> row) & 1 ? -1.0 : 1.0;
      if (r.determinant() > 0) out.push_back(r);
    }
  return out;  // the identity comes first (permutation 0, no signs), so exact data keeps it on ties
}

namespace {

double rms_radius(const PointSet& p) {
  const Eigen::RowVector3d c = p.colwise().mean();
  return std::sqrt((p.rowwise() - c).rowwise().squaredNorm().mean());
}

// One ICP phase from `current`; returns iterations run and leaves the inlier count of the last step.
int icp_phase(const PointSet& src, const NearestNeighbours& gt, double gate, int max_iterations, double tolerance,
              double extent, Similarity& current, size_t& inliers) {
  const double gate_sq = gate * gate;
  PointSet pair_src(src.rows(), 3), pair_dst(src.rows(), 3);
  int it = 0;
  for (; it < max_iterations; ++it) {
    Eigen::Index n = 0;
    for (Eigen::Index i = 0; i < src.rows(); ++i) {
      const auto [j, d_sq] = gt.nearest(current.apply(Eigen::Vector3d(src.row(i).transpose())));
      if (d_sq < gate_sq) {
        pair_src.row(n) = src.row(i);
        pair_dst.row(n) = gt.points().row(j);
        ++n;
      }
    }
    inliers = static_cast<size_t>(n);
    if (n < 3) break;
    const Similarity next = umeyama_similarity(pair_src.topRows(n), pair_dst.topRows(n));
    const double change = std::abs(next.scale - current.scale) / current.scale +
                          (next.rotation - current.rotation).norm() +
                          (next.translation - current.translation).norm() / extent;
    current = next;
    if (change < tolerance) {
      ++it;
      break;
    }
  }
  return it;
}

}  // namespace

IcpResult align_similarity(const PointSet& pred, const PointSet& gt, const IcpOptions& options) {
  check_points(pred, "ICP prediction");
  check_points(gt, "ICP truth");
  if (!(options.gate > 0)) throw std::runtime_error(fmt::format("ICP gate is {}, expected > 0", options.gate));
  if (options.keep_starts < 1)
    throw std::runtime_error(fmt::format("ICP keep_starts is {}, expected >= 1", options.keep_starts));
  const NearestNeighbours gt_tree(gt, "ICP truth");
  const PointSet src = sample_points(pred, options.max_points, options.seed);
  const PointSet src_small = sample_points(pred, options.coarse_points, options.seed);
  const NearestNeighbours gt_small(sample_points(gt, options.coarse_points, options.seed), "ICP truth sample");
  const Eigen::Vector3d c_pred = pred.colwise().mean().transpose();
  const Eigen::Vector3d c_gt = gt.colwise().mean().transpose();
  const double r_pred = rms_radius(pred), r_gt = rms_radius(gt);
  // A single point (or all points equal) has no extent; fall back to unit scale and a unit length.
  const double s0 = r_pred > 0 && r_gt > 0 ? r_gt / r_pred : 1.0;
  const double extent = r_gt > 0 ? r_gt : 1.0;
  const double no_gate = std::numeric_limits<double>::infinity();

  // Stage 1, every start on small samples: cheap, and enough to tell which basins are worth refining.
  struct Candidate {
    Similarity transform;
    double score = 0;
    int start = 0;
    int iterations = 0;
  };
  const auto starts = cube_rotations();
  std::vector<Candidate> candidates;
  for (size_t k = 0; k < starts.size(); ++k) {
    Candidate c;
    c.start = static_cast<int>(k);
    c.transform.scale = s0;
    c.transform.rotation = starts[k];
    c.transform.translation = c_gt - s0 * (starts[k] * c_pred);
    size_t inliers = 0;
    c.iterations = icp_phase(src_small, gt_small, no_gate, options.coarse_iterations, options.coarse_tolerance, extent,
                             c.transform, inliers);
    // Symmetric score: a one-sided one would reward shrinking the prediction onto part of the truth.
    c.score = chamfer_squared(
        chamfer_distances(NearestNeighbours(c.transform.apply(src_small), "aligned prediction"), gt_small));
    candidates.push_back(c);
  }
  std::stable_sort(candidates.begin(), candidates.end(),
                   [](const Candidate& a, const Candidate& b) { return a.score < b.score; });
  candidates.resize(std::min(candidates.size(), static_cast<size_t>(options.keep_starts)));

  // Stage 2, the best few: converge ungated on the larger sample, then with the gate; judge on all points.
  IcpResult best;
  best.cd_squared = std::numeric_limits<double>::infinity();
  for (Candidate& c : candidates) {
    size_t inliers = 0;
    c.iterations +=
        icp_phase(src, gt_tree, no_gate, options.coarse_iterations, options.tolerance, extent, c.transform, inliers);
    c.iterations += icp_phase(src, gt_tree, options.gate, options.gated_iterations, options.tolerance, extent,
                              c.transform, inliers);
    const NearestNeighbours aligned(c.transform.apply(pred), "aligned prediction");
    const double cd = chamfer_squared(chamfer_distances(aligned, gt_tree));
    if (cd < best.cd_squared) {
      best.transform = c.transform;
      best.cd_squared = cd;
      best.start = c.start;
      best.iterations = c.iterations;
      best.inliers = inliers;
    }
  }
  return best;
}

}  // namespace handsplat::eval
