// The procedural hand models bundled in data/models, loaded once per test process, and a synthetic
// sequence written to a folder (models/synth/generator.hpp), for the trainer's end-to-end tests.
#pragma once

#include <filesystem>

#include "handsplat/io/sequence.hpp"
#include "handsplat/models/hand_model.hpp"
#include "handsplat/models/synth/generator.hpp"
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

}  // namespace handsplat::test
