// The procedural hand models bundled in data/models, loaded once per test process, and a synthetic
// sequence written to a folder (models/synth/generator.hpp), and a small training configuration, for
// the trainer's end-to-end tests, and the options of a quiet run of one.
#pragma once

#include <filesystem>

#include "handsplat/io/sequence.hpp"
#include "handsplat/models/hand_model.hpp"
#include "handsplat/models/synth/generator.hpp"
#include "handsplat/train/config.hpp"
#include "handsplat/train/reconstruct.hpp"
#include "support/source_dir.hpp"

namespace handsplat::test {

inline const models::HandModel& procedural_hand(io::Agent side) {
  static const models::HandModel r = models::HandModel::load(source_dir() / "data" / "models" / "procedural_right");
  static const models::HandModel l = models::HandModel::load(source_dir() / "data" / "models" / "procedural_left");
  return side == io::Agent::kLeft ? l : r;
}

inline void write_synthetic_sequence(const std::filesystem::path& dir, const models::synth::SynthOptions& options) {
  io::write_sequence(dir, models::synth::generate_synthetic(options, procedural_hand(io::Agent::kRight),
                                                            procedural_hand(io::Agent::kLeft))
                              .sequence);
}

// A small box sequence with exact initial parameters (seed 5, 128²): the trainer's tests check that
// training keeps, or brings back, what is already right.
inline models::synth::SynthOptions exact_box_options(
    int frames, models::synth::ShadingModel shading = models::synth::ShadingModel::kLambert) {
  models::synth::SynthOptions so;
  so.frames = frames;
  so.width = so.height = 128;
  so.object = "box";
  so.seed = 5;
  so.noise = 0;
  so.shading = shading;
  return so;
}

// The fast profile shrunk for the trainer's end-to-end tests: `gaussians` per agent, a 16² x 8
// triplane, 16-wide decoders and fixed-order gradient sums, so a run takes seconds and repeats bit
// for bit.
inline train::TrainConfig tiny_train_config(int gaussians) {
  auto c = train::profile_config("fast");
  c.agents.hand_gaussians = gaussians;
  c.agents.object_gaussians = gaussians;
  c.agents.triplane_resolution = 16;
  c.agents.triplane_channels = 8;
  c.agents.appearance = {16};
  c.agents.deformation = {16};
  c.deterministic = true;
  return c;
}

// The fast profile's stage 1 alone, shortened (150 iterations, 1024 Gaussians per agent, fixed-order
// gradient sums): the fits of a small exact sequence in train.fit_exact and train.fit_densify.
inline train::TrainConfig short_fit_config() {
  auto c = train::profile_config("fast");
  c.agents.hand_gaussians = 1024;
  c.agents.object_gaussians = 1024;
  c.single.iterations = 150;
  c.joint.iterations = 0;
  c.deterministic = true;
  return c;
}

// A reconstruction of `seq_dir` into `out_dir` with `config` and the bundled hand models, quiet and
// without the output files (checkpoints and summary only).
inline train::ReconstructOptions quiet_run_options(const std::filesystem::path& seq_dir,
                                                   const std::filesystem::path& out_dir,
                                                   const train::TrainConfig& config) {
  train::ReconstructOptions o;
  o.sequence_dir = seq_dir;
  o.models_dir = source_dir() / "data" / "models";
  o.out_dir = out_dir;
  o.config = config;
  o.quiet = true;
  o.write_outputs = false;
  return o;
}

}  // namespace handsplat::test
