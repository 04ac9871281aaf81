// Similarity alignment for the object-shape metrics (CD, F5, F10): bounding-box centring, Umeyama's
// closed form, and scaled point-to-point ICP with distance gating from several starting rotations.
// Partners: host/eval/alignment.cpp, tests/eval/test_alignment.cpp, metrics.hpp, evaluation.hpp.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "handsplat/eval/metrics.hpp"

namespace handsplat::eval {

// x -> scale · rotation · x + translation.
struct Similarity {
  double scale = 1;
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();

  Eigen::Vector3d apply(const Eigen::Vector3d& x) const { return scale * (rotation * x) + translation; }
  PointSet apply(const PointSet& points) const;
};

// The points minus the centre of their axis-aligned bounding box. Throws on an empty or non-finite set.
PointSet centre_bounding_box(const PointSet& points);

// The least-squares similarity with dst_i ≈ s R src_i + t over paired rows (Umeyama 1991, "Least-squares
// estimation of transformation parameters between two point patterns", with its reflection fix).
// Throws on different row counts or fewer than 3 pairs.
Similarity umeyama_similarity(const PointSet& src, const PointSet& dst);

// The 24 proper rotations of the cube (axis permutations with signs, determinant +1); their covering
// radius is about 62.8°, so one of them starts within reach of ICP's basin for most shapes.
std::vector<Eigen::Matrix3d> cube_rotations();

struct IcpOptions {
  double gate = 1.0;               // pairs farther apart than this are dropped in the gated phase (cm)
  int coarse_iterations = 30;      // ungated iterations, so a start far from the truth can still converge
  int gated_iterations = 50;       // then iterations with the gate
  double coarse_tolerance = 1e-6;  // stage 1 only needs the basin, not the last digit
  double tolerance = 1e-10;        // stop a phase when the transform moves less than this (relative)
  size_t coarse_points = 500;      // stage 1 samples of prediction and truth
  size_t max_points = 2000;        // stage 2 sample of the prediction (the truth is used whole)
  int keep_starts = 4;             // starts refined in stage 2
  uint64_t seed = 1;               // for the samples
};

struct IcpResult {
  Similarity transform;   // maps the prediction onto the truth
  double cd_squared = 0;  // chamfer_squared of the full aligned prediction against the truth
  int start = 0;          // which of cube_rotations() won
  int iterations = 0;     // iterations of the winning start, all phases
  size_t inliers = 0;     // gated pairs in its last iteration
};

// Aligns pred to gt (both already centred, in cm). Every step of ICP pairs each sampled predicted point
// with its nearest truth point (only pairs closer than `gate` in the gated phase) and solves Umeyama on
// those pairs; a step with fewer than 3 pairs ends the phase. Stage 1: from each of the 24 cube
// rotations R0, with scale s0 = rms(gt)/rms(pred) about the centroids and the centroids matched, run
// the ungated phase on coarse_points-samples of both sets and score by their symmetric squared Chamfer.
// Stage 2: the keep_starts best run ungated then gated ICP on max_points of the prediction against the
// whole truth; the one with the lowest full-set squared Chamfer distance wins.
// Throws on empty or non-finite sets, gate <= 0 or keep_starts < 1.
IcpResult align_similarity(const PointSet& pred, const PointSet& gt, const IcpOptions& options = {});

}  // namespace handsplat::eval
