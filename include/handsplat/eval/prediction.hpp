// What `handsplat evaluate` reads: a reconstruction's output folder (prediction.json plus the object
// Gaussians' PLY, docs/evaluation.md), or a sequence's initial estimate, turned with the hand model
// into per-frame geometry and scored against the sequence's ground truth. Partners:
// host/eval/prediction.cpp, tests/eval/test_prediction.cpp, host/cli/cmd_evaluate.cpp, io/sequence.hpp.
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "handsplat/eval/evaluation.hpp"
#include "handsplat/io/sequence.hpp"
#include "handsplat/models/hand_model.hpp"

namespace handsplat::eval {

inline constexpr const char* kPredictionFile = "prediction.json";
inline constexpr const char* kPredictionFormat = "handsplat-prediction";
inline constexpr int kPredictionVersion = 1;
inline constexpr size_t kMaxObjectPoints = 10000;  // challenge submissions sample at most 10k object points

// One predicted hand: its parameter track and, per frame, whether it was predicted at all.
struct PredictedHand {
  io::HandTrack track;      // Φ, Γ, θ, β per frame (vertices unused)
  std::vector<bool> valid;  // [T]; false: no prediction in that frame (scored as absent)
};

// PRED_DIR/prediction.json as parsed (see docs/evaluation.md for the file).
struct Prediction {
  std::filesystem::path dir;
  std::string hand_model;      // model the hand parameters belong to; empty on disk = the sequence's
  std::vector<int> frames;     // [T] sequence frame index of each predicted frame
  bool frames_listed = false;  // frames came from the file's "frames" (else 0..T-1 from object.rotation)
  std::optional<PredictedHand> right, left;
  // Object Gaussians: mesh.vertices are the canonical centres (at most kMaxObjectPoints after seeded
  // sampling; no faces), mesh_file the PLY; X_cam = R(rotation[t]) (scale · X) + translation[t].
  io::ObjectTrack object;
  std::string object_file;  // the PLY's name as written in the JSON, relative to dir

  int num_frames() const { return static_cast<int>(frames.size()); }
};

// Reads and checks PRED_DIR/prediction.json and its object PLY (io::read_gaussian_ply; only x, y, z are
// used). Throws std::runtime_error naming the file, the field, what was found and what was expected.
Prediction read_prediction(const std::filesystem::path& dir, size_t max_object_points = kMaxObjectPoints,
                           uint64_t seed = 1);
// Writes dir/prediction.json atomically from p (frames, hands, object pose and p.object_file). The PLY
// it names is written by the caller (io::write_gaussian_ply of the object scene).
void write_prediction_json(const std::filesystem::path& dir, const Prediction& p);

// The right and left models a set of parameters belongs to: <models_dir>/<name>_right and _left
// (e.g. data/models/procedural_right), each loaded only when asked for.
struct HandModels {
  std::optional<models::HandModel> right, left;
};
HandModels load_hand_models(const std::filesystem::path& models_dir, const std::string& name, bool right, bool left);

// Joints21 (metres, camera) of frame t of a track, with the track's flat_hand_mean convention.
Joints21 hand_joints(const models::HandModel& model, const io::HandTrack& track, int t);

// Per-frame geometry of a sequence state (initial estimate or truth) at the given state frame indices:
// the posed object mesh vertices (has_object false when the state has none, e.g. a hands-only truth)
// and both hands' joints where the state has them. `what` names the
// state in errors ("ground truth", "initial estimate").
std::vector<FrameGeometry> state_geometry(const io::SequenceState& state, const HandModels& models,
                                          const std::vector<int>& frames, const std::string& what);
// Per-frame geometry of a prediction: the posed Gaussian centres and the joints of every valid hand.
std::vector<FrameGeometry> prediction_geometry(const Prediction& p, const HandModels& models);

// `handsplat evaluate PRED_DIR --gt SEQ_DIR`: loads the sequence (no images), its ground truth and the
// prediction, matches the prediction's frames to the sequence's, and evaluates. Throws when the sequence
// has no ground truth, a frame is out of range, or the frame counts differ without a "frames" list.
Evaluation evaluate_prediction_folder(const std::filesystem::path& pred_dir, const std::filesystem::path& seq_dir,
                                      const std::filesystem::path& models_dir, const EvalOptions& options = {});
// `handsplat evaluate --initial --gt SEQ_DIR`: the sequence's own initial estimate against its truth.
Evaluation evaluate_initial_estimate(const std::filesystem::path& seq_dir, const std::filesystem::path& models_dir,
                                     const EvalOptions& options = {});

// to_json(evaluation) written atomically (temp file in the same folder, then rename), 2-space indented.
void write_evaluation_json(const std::filesystem::path& path, const Evaluation& evaluation);

}  // namespace handsplat::eval
