// One output folder of `handsplat reconstruct`, reopened for looking at: the sequence and hand models
// its run.json names, loaded with its config.json's frame options, and the agents of every stage it
// holds (the initial estimate; stage 1 from checkpoints/single_<agent>.bin; stage 2 from those decoders
// and checkpoints/joint.bin's tracks), posed on the device exactly as training poses them. Safe to
// call from many threads (one device queue, one lock). Partners: host/view/output_scene.cpp,
// host/view/server.cpp, docs/viewer.md, tests/view/test_server.py.
#pragma once

#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "handsplat/cl/context.hpp"
#include "handsplat/eval/prediction.hpp"
#include "handsplat/io/sequence.hpp"
#include "handsplat/train/agent_model.hpp"
#include "handsplat/train/config.hpp"

namespace handsplat::view {

// A request for something the folder does not have (a frame out of range, an unknown stage or
// agent): the server answers 404 with the message.
struct NotFound : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// Stage names, in training order, as summary.json spells them.
inline const std::vector<std::string> kStageNames = {"initial", "single", "joint"};

class OutputScene {
 public:
  // Throws std::runtime_error naming the file and field for a folder that is not a finished or
  // interrupted reconstruction (no config.json or run.json, a sequence that no longer loads, frames
  // that differ from run.json's).
  OutputScene(const std::filesystem::path& out_dir, const std::string& device);
  ~OutputScene();

  const std::filesystem::path& dir() const { return dir_; }
  const io::Sequence& sequence() const { return sequence_; }
  int num_frames() const { return sequence_.num_frames(); }
  const std::vector<std::string>& stages() const { return stages_; }  // those present, in training order
  std::string device_name() const;

  // What the page needs to set itself up: frames, image size, camera, agents, stages, orbit centre.
  nlohmann::json describe() const;

  // Agent `agent` ("right", "left", "object") of `stage` posed for frame t (0-based, in the loaded
  // frames): activated Gaussians with RGB colours. Throws NotFound naming the valid range or names.
  raster::Gaussians posed_gaussians(const std::string& stage, int t, const std::string& agent);
  io::TriMesh posed_mesh(const std::string& stage, int t, const std::string& agent);
  // Frame t as the training saw it (after downscaling), and the union of its agents' masks (255 inside).
  std::string input_png(int t) const;
  std::string mask_png(int t) const;

 private:
  struct Stage;
  void check_frame(int t) const;
  size_t agent_index(const std::string& agent) const;
  Stage& stage(const std::string& name);  // loads it on first use; call with mutex_ held

  std::filesystem::path dir_;
  train::TrainConfig config_;
  io::Sequence sequence_;
  eval::HandModels hand_models_;
  std::vector<train::AgentSpec> specs_;
  std::vector<std::string> stages_;
  std::unique_ptr<ocl::Context> ctx_;
  std::unique_ptr<ocl::Queue> queue_;
  std::map<std::string, std::unique_ptr<Stage>> loaded_;
  std::mutex mutex_;
};

}  // namespace handsplat::view
