// Stage 2 ("joint train"): every agent rendered together on one merged queue, against the frame
// masked by the union of the masks, minimising L_basic (SSIM, VGG) + L_mask + L_contact (eq. 8) over
// the hands' per-frame translations Γ only (optionally also their global orientations Φ, as the
// released code does). Everything else stays as stage 1 left it.
// Partners: host/train/joint_stage.cpp, host/train/reconstruct.cpp.
#pragma once

#include <filesystem>
#include <vector>

#include "handsplat/train/agent_model.hpp"
#include "handsplat/train/run_state.hpp"
#include "handsplat/train/single_stage.hpp"

namespace handsplat::train {

// agents: the present agents (hands and object) in io::kAllAgents order, built in ctx from their
// stage-1 checkpoints. Resumes from `checkpoint` when resume and it exists; saves it every
// config.checkpoint_every iterations, at the end and when stopped (then throws Interrupted).
StageResult run_joint_stage(ocl::Context& ctx, ocl::Queue& q, const std::vector<AgentModel*>& agents,
                            const RunShared& shared, const std::filesystem::path& checkpoint, bool resume);

}  // namespace handsplat::train
