// resume_key / check_resume_key. Partners: include/handsplat/train/checkpoint_key.hpp.
#include "handsplat/train/checkpoint_key.hpp"

#include <fmt/format.h>

#include <stdexcept>

namespace handsplat::train {

nlohmann::json resume_key(const TrainConfig& config) {
  nlohmann::json j = to_json(config);
  j.erase("output");
  j.erase("profile");  // the values matter, not the name they started from
  j["schedule"].erase("log_every");
  j["schedule"].erase("checkpoint_every");
  j["schedule"].erase("parallel");
  j["schedule"].erase("fission");
  return j;
}

nlohmann::json single_stage_key(const TrainConfig& config) {
  nlohmann::json j = resume_key(config);
  j.erase("joint");
  return j;
}

void check_resume_key(const io::TensorArchive& archive, const std::filesystem::path& path, const nlohmann::json& key,
                      const std::string& stage, const std::string& agent) {
  const auto& meta = archive.meta();
  if (meta.value("stage", std::string()) != stage || meta.value("agent", std::string()) != agent)
    throw std::runtime_error(fmt::format("{}: checkpoint of stage '{}' agent '{}', expected stage '{}' agent '{}'",
                                         path.string(), meta.value("stage", std::string("?")),
                                         meta.value("agent", std::string("?")), stage, agent));
  if (!meta.contains("config") || meta["config"] == key) return;
  const auto diff = nlohmann::json::diff(meta["config"], key);
  const std::string field = diff.empty() ? "?" : diff[0].value("path", std::string("?"));
  throw std::runtime_error(
      fmt::format("{}: written by a run with another configuration (first difference at '{}'); resume with the same "
                  "configuration or start a new output folder",
                  path.string(), field));
}

}  // namespace handsplat::train
