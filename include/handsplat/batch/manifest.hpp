// A set of sequences to reconstruct as one batch (docs/batch.md): each sequence's folder, its name (the
// output folder ROOT/<name>/), optional overrides of the base configuration and an optional ground-truth
// folder; the output root; the base configuration (a built-in profile, a configuration file or an inline
// object). Everything is checked on load; errors name the manifest, the entry and the field.
// Partners: host/batch/manifest.cpp, tests/batch/test_manifest.cpp, batch/runner.hpp.
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "handsplat/train/config.hpp"

namespace handsplat::batch {

inline constexpr const char* kManifestFormat = "handsplat-manifest";
inline constexpr int kManifestVersion = 1;

struct ManifestSequence {
  std::string name;            // ROOT/<name>/; [A-Za-z0-9][A-Za-z0-9._-]*, unique in the manifest
  std::filesystem::path path;  // the sequence folder (absolute); its existence is checked when it runs
  std::filesystem::path
      ground_truth;  // a sequence folder holding the truth (absolute); empty: the sequence's own, if any
  nlohmann::json overrides = nlohmann::json::object();  // fields of the configuration this sequence changes
  train::TrainConfig config;                            // base configuration with the overrides applied, validated
};

struct Manifest {
  std::filesystem::path file;    // where it was read from ("" when parsed from memory)
  std::filesystem::path output;  // output root (absolute); empty when the manifest names none
  std::filesystem::path models;  // hand models folder (absolute); empty: the caller's default
  std::string base;  // the base configuration in words: "profile fast", "config /abs/short.json", "inline config"
  std::vector<ManifestSequence> sequences;
};

// Reads and checks the manifest; relative paths in it are relative to the manifest's own folder.
// Throws std::runtime_error "<file>: sequences[1] (\"box\"): field 'path' ..." on any problem.
Manifest load_manifest(const std::filesystem::path& file);
// The same from a parsed document; `file` names it in errors and `base_dir` anchors its relative paths.
Manifest parse_manifest(const nlohmann::json& j, const std::filesystem::path& file,
                        const std::filesystem::path& base_dir);

}  // namespace handsplat::batch
