// Which checkpoints a run may resume: the configuration fields that change the result (everything
// but logging, checkpoint spacing, scheduling and outputs) are stored in every checkpoint's metadata
// and must match. Partners: host/train/checkpoint_key.cpp, single_stage.cpp, joint_stage.cpp.
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

#include "handsplat/io/tensor_archive.hpp"
#include "handsplat/train/config.hpp"

namespace handsplat::train {

nlohmann::json resume_key(const TrainConfig& config);
// The part stage 1 depends on (resume_key without joint.*): a finished stage 1 can be reused by runs
// that differ only in their joint stage.
nlohmann::json single_stage_key(const TrainConfig& config);

// Throws std::runtime_error naming the file and the first differing field (or a wrong stage/agent).
void check_resume_key(const io::TensorArchive& archive, const std::filesystem::path& path, const nlohmann::json& key,
                      const std::string& stage, const std::string& agent);

}  // namespace handsplat::train
