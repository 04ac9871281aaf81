// The sequence folder (docs/sequence_format.md): frames, per-agent masks, intrinsics, the initial
// estimate and optional ground truth. The loader validates everything before returning and reports
// every problem at once. Partners: host/io/sequence.cpp (load), host/io/sequence_write.cpp (write),
// tests/io/test_sequence.cpp; written by the generator (models/synth/generator.hpp), tools/convert_hold.py.
#pragma once

#include <Eigen/Core>
#include <array>
#include <filesystem>
#include <map>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "handsplat/io/mesh_io.hpp"
#include "handsplat/raster/camera.hpp"

namespace handsplat::io {

// Agents in the fixed order used for mask arrays and ID buffers (id = index + 1).
enum class Agent { kRight = 0, kLeft = 1, kObject = 2 };
inline constexpr int kNumAgents = 3;
inline constexpr std::array<Agent, kNumAgents> kAllAgents = {Agent::kRight, Agent::kLeft, Agent::kObject};
const char* agent_name(Agent agent);  // "right", "left", "object"
// Parses "right" / "left" / "object"; returns false on anything else.
bool parse_agent(const std::string& name, Agent& agent);

// HOLD's single-channel label map (mask/*.png in its build/ folder).
inline constexpr int kHoldLabelBackground = 0;
inline constexpr int kHoldLabelObject = 50;
inline constexpr int kHoldLabelRight = 150;
inline constexpr int kHoldLabelLeft = 250;

// Pinhole intrinsics in pixels, OpenCV axes, pixel (i, j) centred at (i + 0.5, j + 0.5).
struct Intrinsics {
  double fx = 0, fy = 0, cx = 0, cy = 0;
  int width = 0, height = 0;

  // The camera is the world frame of a sequence: world_to_camera = identity.
  raster::Camera camera() const;
  // Intrinsics of the same camera resampled to new_width x new_height: with pixel edges at integer
  // coordinates, u' = u * new_width / width exactly, so fx and cx scale by that ratio (fy, cy likewise).
  Intrinsics resized(int new_width, int new_height) const;
};

// Per-frame parameters of one hand in the camera frame, MANO convention (models/hand_model.hpp):
// vertices = Γ + R(Φ)(LBS(θ, β) - J_0) + J_0. Angles in radians (axis-angle), metres.
struct HandTrack {
  // θ is relative to hands_mean unless flat_hand_mean (HOLD and ARCTIC: false).
  bool flat_hand_mean = false;
  std::vector<Eigen::Vector3d> global_orient;           // Φ  [T][3]
  std::vector<Eigen::Vector3d> transl;                  // Γ  [T][3]
  std::vector<Eigen::Matrix<double, 45, 1>> hand_pose;  // θ  [T][45]
  std::vector<Eigen::Matrix<double, 10, 1>> betas;      // β  [T][10] (a single [10] on disk is repeated)
  // Ground truth only, optional: posed vertices per frame, camera frame ([T, V, 3] float32 .npy on disk).
  std::vector<Points3> vertices;        // [T] of [V, 3]
  std::filesystem::path vertices_file;  // empty when none

  int num_frames() const { return static_cast<int>(global_orient.size()); }
};

// A rigid object: X_cam = R(rotation[t]) (scale · X_canonical) + translation[t].
struct ObjectTrack {
  std::filesystem::path mesh_file;  // as resolved against the sequence folder
  TriMesh mesh;                     // canonical mesh (object frame, before scale)
  double scale = 1.0;
  std::vector<Eigen::Vector3d> rotation;     // axis-angle [T][3]
  std::vector<Eigen::Vector3d> translation;  // metres   [T][3]

  int num_frames() const { return static_cast<int>(rotation.size()); }
  // [V, 3] vertices of frame t in the camera frame.
  Points3 posed_vertices(int t) const;
};

// The state of every agent over the frames: the initial estimate or the ground truth.
struct SequenceState {
  std::optional<HandTrack> right, left;
  std::optional<ObjectTrack> object;

  const std::optional<HandTrack>& hand(Agent side) const { return side == Agent::kLeft ? left : right; }
  std::optional<HandTrack>& hand(Agent side) { return side == Agent::kLeft ? left : right; }
};

struct SequenceFrame {
  int source_index = 0;                   // index in the full frame list (before sub-sampling)
  std::filesystem::path image_file;       // absolute
  cv::Mat image;                          // CV_8UC3, RGB order (not OpenCV's BGR); empty if not loaded
  std::array<cv::Mat, kNumAgents> masks;  // CV_8UC1, 1 = agent visible, 0 = not; empty for absent agents
};

struct Sequence {
  std::filesystem::path root;
  std::string name;
  std::string hand_model = "procedural";  // which hand model the parameters belong to: "procedural" or "mano"
  Intrinsics intrinsics;                  // of the loaded (possibly downscaled) images
  std::vector<Agent> agents;              // present agents, in kAllAgents order
  std::vector<SequenceFrame> frames;
  SequenceState initial;
  std::optional<SequenceState> ground_truth;  // evaluation only
  // How a synthetic sequence was made, where it differs from the generator's defaults (sequence.json
  // "generator", e.g. {"shading": "flat"}); empty for others. Informative only: nothing reads it back
  // into training.
  std::map<std::string, std::string> generator;

  bool has(Agent agent) const;
  int num_frames() const { return static_cast<int>(frames.size()); }
};

struct SequenceLoadOptions {
  int first = 0;                  // first frame kept (index in the full list)
  int count = -1;                 // frames kept after sub-sampling; -1 = all up to the end
  int stride = 1;                 // keep every stride-th frame from `first`
  int downscale = 1;              // integer factor: images become round(W / k) x round(H / k), intrinsics follow
  bool load_images = true;        // false: check that frame/mask files exist, do not decode them
  bool load_ground_truth = true;  // false: gt.json is neither read nor checked
};

// Loads and checks a sequence folder. Every problem found (missing files, frame counts that disagree,
// image or mask sizes that differ from the intrinsics, non-binary masks, non-finite or mis-sized
// parameters, invalid meshes) is collected and thrown as one std::runtime_error, one line per problem,
// each naming the file and the field. Images and masks are decoded only for the selected frames.
Sequence load_sequence(const std::filesystem::path& dir, const SequenceLoadOptions& options = {});

struct SequenceWriteOptions {
  int jpeg_quality = 92;  // frames are written as .jpg unless png_frames
  bool png_frames = false;
  bool write_gt_vertices = true;  // store HandTrack::vertices of the ground truth as .npy
};

// Writes a sequence folder (images, per-agent masks, sequence.json, initial.json, gt.json when
// ground_truth is set, canonical meshes under meshes/). Every file is written atomically; the object
// meshes are written as meshes/object_initial.ply and meshes/object_gt.ply. Frames must hold images and
// masks for every present agent at the intrinsics' size.
void write_sequence(const std::filesystem::path& dir, const Sequence& sequence,
                    const SequenceWriteOptions& options = {});

}  // namespace handsplat::io
