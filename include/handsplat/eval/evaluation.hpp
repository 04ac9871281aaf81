// A sequence's scores as HOLD and the ARCTIC challenge compute them, from per-frame geometry in the
// camera frame: CD_h (hand-relative Chamfer), CD / F5 / F10 (object shape after similarity alignment)
// and MPJPE. Partners: host/eval/evaluation.cpp, tests/eval/test_evaluation.cpp, docs/evaluation.md.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "handsplat/eval/alignment.hpp"
#include "handsplat/eval/metrics.hpp"

namespace handsplat::eval {

// 21 joints in the order of models::kJointNames; row 0 is the wrist, the root of CD_h and MPJPE.
using Joints21 = Eigen::Matrix<double, 21, 3, Eigen::RowMajor>;

// One frame of a prediction or of the truth, metres, camera frame.
struct FrameGeometry {
  int frame_id = -1;                    // reported in "frames" (e.g. the sequence's source index); -1: position
  PointSet object;                      // [n, 3] object vertices or Gaussian centres, n >= 1
  bool has_object = true;               // false: no object on this side (e.g. a hands-only truth)
  std::optional<Joints21> right, left;  // absent when that hand is not predicted / not annotated
};

struct EvalOptions {
  size_t cd_h_points = 3000;  // object points sampled per frame and set for CD_h (HOLD's 3000)
  uint64_t seed = 1;          // for that sampling (the same subset in every frame of equal size)
  IcpOptions icp;             // object alignment for CD / F5 / F10 (cm)
};

// Scores of one frame; a hand is scored only where both prediction and truth have it.
struct FrameScores {
  int frame = 0;
  std::optional<double> cd_h, cd_h_right, cd_h_left;     // cm², cd_h = mean of the scored hands
  std::optional<double> cd_h_cm;                         // cm, the non-squared CD_h, same mean
  std::optional<double> mpjpe, mpjpe_right, mpjpe_left;  // mm, root-relative
};

struct Evaluation {
  std::optional<double> cd_h;        // cm², mean of the frames' cd_h over frames with a scored hand
  std::optional<double> cd_h_left;   // cm², mean over frames where the left hand is scored
  std::optional<double> cd_h_right;  // cm², likewise for the right
  std::optional<double> cd_h_cm;     // cm, non-squared variant, averaged like cd_h
  std::optional<double> cd;          // cm², object shape, first frame, after alignment
  std::optional<double> f5, f10;     // %, object shape at 0.5 cm and 1 cm
  std::optional<double> mpjpe;       // mm, frames' mean over scored hands, averaged like cd_h
  std::vector<FrameScores> frames;
  std::vector<std::string> warnings;  // e.g. "left hand: missing from the prediction in 3 of 300 frames ..."
  Similarity object_alignment;        // prediction -> truth, both bounding-box centred, in cm
};

// Compares prediction and truth frame by frame (same count, same order). Throws std::runtime_error on
// no frames, different frame counts, an empty or non-finite object point set (where has_object) or
// non-finite joints, naming the side ("prediction" / "truth") and the frame. A hand missing on one side
// only is not an error: it is left out of that frame (scored as absent, never as zero) and summarised
// in warnings. Without an object on both sides a frame has no CD_h (MPJPE still counts), and without one
// in the first frame CD, F5 and F10 are absent.
Evaluation evaluate(const std::vector<FrameGeometry>& pred, const std::vector<FrameGeometry>& gt,
                    const EvalOptions& options = {});

// {"cd_h", "cd_h_left", "cd_h_right", "cd_h_cm", "cd", "f5", "f10", "mpjpe", "frames"}; an absent value
// is null. Each entry of "frames": {"frame", "cd_h", "cd_h_right", "cd_h_left", "cd_h_cm", "mpjpe",
// "mpjpe_right", "mpjpe_left"}.
nlohmann::json to_json(const Evaluation& evaluation);

// A fixed-width table of the sequence values with units, then the warnings; `title` heads it if given.
std::string format_table(const Evaluation& evaluation, const std::string& title = "");

}  // namespace handsplat::eval
