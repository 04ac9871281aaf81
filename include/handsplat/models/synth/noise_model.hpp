// The initial estimate of a synthetic sequence: ground truth corrupted the way monocular estimators
// fail — depth errors along the camera ray, hand-object translation errors (hands floating off or
// sinking in), pose and shape noise, per-frame jitter, a scale error and a coarser object mesh.
// Partners: host/models/synth/noise_model.cpp, models/synth/generator.hpp, tests/models/test_synth.cpp.
#pragma once

#include "handsplat/io/sequence.hpp"
#include "handsplat/models/hand_model.hpp"

namespace handsplat::models::synth {

// Standard deviations at level 1 (they scale linearly with `level`; level 0 leaves parameters exact).
struct NoiseOptions {
  double level = 1.0;
  unsigned long long seed = 0;
  double hand_depth = 0.035;          // m, per hand, along the ray through the wrist (+ slow drift)
  double hand_object = 0.015;         // m, per hand, along object centre -> wrist (+ slow drift)
  double object_depth = 0.025;        // m, along the ray through the object centre
  double object_rotation = 0.12;      // rad, constant bias
  double object_scale = 0.05;         // relative
  double hand_orient = 0.10;          // rad, constant bias of Φ
  double hand_pose = 0.15;            // rad per θ component, constant bias
  double hand_shape = 0.8;            // per β component, constant
  double jitter_rotation = 0.035;     // rad per frame (Φ, θ, object rotation)
  double jitter_translation = 0.004;  // m per frame and axis
};

// Returns the corrupted state. `coarse_mesh` replaces the object's mesh (the estimate's canonical
// mesh); `right` / `left` are the models the hand parameters belong to (for the wrist position).
io::SequenceState corrupt_estimate(const io::SequenceState& truth, const io::TriMesh& coarse_mesh,
                                   const HandModel& right, const HandModel& left, const NoiseOptions& options);

}  // namespace handsplat::models::synth
