// What a reconstruction writes besides checkpoints: canonical Gaussians as standard 3DGS PLY, the
// prediction folder `handsplat evaluate` reads, and per frame the renders (input camera and a side
// view) as PNG and video, RGB/alpha/depth EXR, posed meshes and the optimised parameters; the PSNR of
// each stage, in the union and per agent, with its diagnostic pictures (train/diagnostics.hpp).
// Every file is written atomically. Partners: host/train/outputs.cpp, docs/training.md, docs/evaluation.md.
#pragma once

#include <array>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "handsplat/eval/prediction.hpp"
#include "handsplat/train/agent_model.hpp"
#include "handsplat/train/config.hpp"

namespace handsplat::train {

// Canonical Gaussians (colour features(3) in [0, 1]) as a 3DGS PLY with SH degree 0, so common splat
// viewers open it: f_dc = (rgb − 0.5) / C0, opacity as a logit (clamped inside (0, 1)), log scales.
void write_canonical_ply(const std::filesystem::path& path, const raster::Gaussians& canonical);

// A prediction folder (docs/evaluation.md): prediction.json with every present hand's track, the object
// pose and scale, and object.ply with the object's canonical points (Gaussian centres, or for the
// initial estimate its mesh vertices). Frames are the sequence's source indices.
struct PredictionTracks {
  std::optional<io::HandTrack> right, left;
  std::optional<io::ObjectTrack> object;
  std::vector<float> object_points;  // [n, 3] canonical (before the object's scale)
};
void write_prediction_folder(const std::filesystem::path& dir, const io::Sequence& sequence,
                             const PredictionTracks& tracks);
PredictionTracks tracks_of(const io::Sequence& sequence, const std::vector<AgentModel*>& agents,
                           const std::vector<float>& object_points);

// Agent's mesh at frame t of its track: a hand's model posed by (Φ, θ, β, Γ), the object's initial mesh
// under its pose and scale; what meshes/ holds and `handsplat view` shows.
io::TriMesh posed_mesh(const AgentModel& agent, const io::Sequence& sequence, int t);

// A camera that looks at `centre` from the side: the input camera orbited by `degrees` about the
// vertical (image y) axis through centre, same intrinsics.
raster::Camera side_camera(const raster::Camera& input, const Eigen::Vector3d& centre, double degrees);

// PSNR of the joint render (every agent, over black, input camera) against the frames, each a mean
// over frames: inside the union of the masks, and inside each agent's own (visible) mask, skipping
// frames where that mask is empty. An agent that is absent or never visible has no value.
struct SequencePsnr {
  double masked = 0.0;
  std::array<std::optional<double>, io::kNumAgents> agent;
};
// {"right": dB, "left": dB, "object": dB} for the sequence's agents (null where there is no value).
nlohmann::json agent_psnr_json(const io::Sequence& sequence, const SequencePsnr& psnr);
// "union 13.52 dB, right 12.10 dB, left 11.03 dB, object 15.20 dB"
std::string format_psnr(const io::Sequence& sequence, const SequencePsnr& psnr);

// Renders of every frame from the input camera and the side view (PNG, video), EXR (R G B A Z of the
// input view), posed meshes and params.json under out_dir, as OutputConfig asks, and the diagnostics of
// `diagnostics_stage` (train/diagnostics.hpp, output.diagnostic_frames of them). Returns the PSNR of
// the input view, and adds warnings (e.g. no video codec).
SequencePsnr write_frame_outputs(ocl::Context& ctx, ocl::Queue& q, const std::filesystem::path& out_dir,
                                 const io::Sequence& sequence, const std::vector<AgentModel*>& agents,
                                 const TrainConfig& config, std::vector<std::string>& warnings,
                                 const std::string& diagnostics_stage = "joint");

// The PSNR of every frame's render, in one rendering pass; with a non-empty `diagnostics_dir` the same
// pass writes the diagnostics of `stage` under diagnostics_dir/diagnostics/ (no other files).
SequencePsnr masked_psnr_of_sequence(ocl::Context& ctx, ocl::Queue& q, const io::Sequence& sequence,
                                     const std::vector<AgentModel*>& agents, const TrainConfig& config,
                                     const std::filesystem::path& diagnostics_dir = {}, const std::string& stage = {});

}  // namespace handsplat::train
