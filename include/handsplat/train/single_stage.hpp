// Stage 1 ("single train") of one agent: the agent rendered alone against the frame masked by its
// own mask, minimising L_basic (SSIM, VGG, LBS) + L_mask + L_render (colour, scale) over the Gaussian
// centres, the triplane, every decoder weight and the agent's per-frame parameters. One call is one
// job: its own queue, rasterizer, losses and optimisers, so the three jobs can run on three threads.
// Partners: host/train/single_stage.cpp, host/train/scheduler.cpp, tests/train/test_reconstruct.cpp.
#pragma once

#include <filesystem>
#include <vector>

#include "handsplat/cl/context.hpp"
#include "handsplat/cl/profiler.hpp"
#include "handsplat/train/agent_model.hpp"
#include "handsplat/train/run_state.hpp"

namespace handsplat::train {

// Trains spec's agent from its initialisation, or from `checkpoint` when resume and the file exists,
// writing `checkpoint` atomically every config.checkpoint_every iterations, at the end and when
// stopped (then throws Interrupted). The trained state ends in the checkpoint file, which the joint
// stage loads. Throws std::runtime_error when a resumed checkpoint belongs to another configuration.
StageResult run_single_stage(ocl::Context& ctx, const AgentSpec& spec, const RunShared& shared,
                             const std::filesystem::path& checkpoint, bool resume);

}  // namespace handsplat::train
