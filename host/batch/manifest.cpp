// The batch manifest: parsing, field checks, and each sequence's configuration as the base with its
// overrides applied through train::config_from_json, so an override is checked exactly as a
// configuration file is. Partners: include/handsplat/batch/manifest.hpp, docs/batch.md.
#include "handsplat/batch/manifest.hpp"

#include <fmt/format.h>

#include <fstream>
#include <functional>
#include <regex>
#include <set>
#include <stdexcept>

namespace handsplat::batch {

namespace fs = std::filesystem;

namespace {

const std::set<std::string> kTopFields = {"format", "version", "output", "profile", "config", "models", "sequences"};
const std::set<std::string> kEntryFields = {"name", "path", "config", "ground_truth"};

std::string field_list(const std::set<std::string>& fields) {
  std::string s;
  for (const auto& f : fields) s += (s.empty() ? "" : ", ") + f;
  return s;
}

[[noreturn]] void fail(const std::string& where, const std::string& what) {
  throw std::runtime_error(fmt::format("{}: {}", where, what));
}

std::string found(const nlohmann::json& v) { return fmt::format("{} ({})", v.dump(), v.type_name()); }

fs::path resolve(const fs::path& base_dir, const std::string& p) {
  const fs::path path(p);
  return (path.is_absolute() ? path : base_dir / path).lexically_normal();
}

std::string string_field(const nlohmann::json& j, const char* key, const std::string& where) {
  const auto& v = j.at(key);
  if (!v.is_string() || v.get<std::string>().empty())
    fail(where, fmt::format("field '{}' is {}, expected a non-empty string", key, found(v)));
  return v.get<std::string>();
}

// A name becomes a folder under the output root: no separators, no hidden or relative names.
bool valid_name(const std::string& name) {
  static const std::regex re("[A-Za-z0-9][A-Za-z0-9._-]*");
  return std::regex_match(name, re);
}

// The base configuration: "profile": NAME, or "config": FILE (relative to the manifest) or an inline object.
train::TrainConfig base_config(const nlohmann::json& j, const std::string& file, const fs::path& base_dir,
                               std::string& described) {
  const bool has_profile = j.contains("profile"), has_config = j.contains("config");
  if (has_profile == has_config)
    fail(file, has_profile ? "give either 'profile' or 'config', not both"
                           : "no base configuration: give 'profile' (paper, released, fast, fast_grasp) or 'config' (a "
                             "file or an object)");
  if (has_profile) {
    const std::string name = string_field(j, "profile", file);
    described = "profile " + name;
    try {
      return train::profile_config(name);
    } catch (const std::invalid_argument& e) {
      fail(file, fmt::format("field 'profile': {}", e.what()));
    }
  }
  const auto& c = j.at("config");
  if (c.is_object()) {
    described = "inline config";
    return train::config_from_json(c, file + ": field 'config'");
  }
  if (!c.is_string() || c.get<std::string>().empty())
    fail(file, fmt::format("field 'config' is {}, expected a configuration file name or an object", found(c)));
  const fs::path path = resolve(base_dir, c.get<std::string>());
  if (!fs::is_regular_file(path)) fail(file, fmt::format("field 'config': {} is not a file", path.string()));
  described = "config " + path.string();
  return train::load_config(path);
}

}  // namespace

Manifest parse_manifest(const nlohmann::json& j, const fs::path& file_path, const fs::path& base_dir) {
  const std::string file = file_path.empty() ? std::string("manifest") : file_path.string();
  if (!j.is_object()) fail(file, fmt::format("expected a JSON object, found {}", j.type_name()));
  for (auto it = j.begin(); it != j.end(); ++it)
    if (!kTopFields.count(it.key()))
      fail(file, fmt::format("unknown field '{}' (fields: {})", it.key(), field_list(kTopFields)));
  if (j.contains("format") && j["format"] != kManifestFormat)
    fail(file, fmt::format("field 'format' is {}, expected \"{}\"", found(j["format"]), kManifestFormat));
  if (j.contains("version") && j["version"] != kManifestVersion)
    fail(file, fmt::format("field 'version' is {}, expected {}", found(j["version"]), kManifestVersion));

  Manifest m;
  m.file = file_path;
  if (j.contains("output")) m.output = resolve(base_dir, string_field(j, "output", file));
  if (j.contains("models")) m.models = resolve(base_dir, string_field(j, "models", file));
  const train::TrainConfig base = base_config(j, file, base_dir, m.base);
  const nlohmann::json base_json = train::to_json(base);

  if (!j.contains("sequences")) fail(file, "no field 'sequences' (expected an array of {\"name\", \"path\"} entries)");
  const auto& seqs = j["sequences"];
  if (!seqs.is_array() || seqs.empty())
    fail(file, fmt::format("field 'sequences' is {}, expected a non-empty array",
                           seqs.is_array() ? "an empty array" : found(seqs)));

  std::set<std::string> names;
  for (size_t i = 0; i < seqs.size(); ++i) {
    const auto& e = seqs[i];
    std::string where = fmt::format("{}: sequences[{}]", file, i);
    if (!e.is_object()) fail(where, fmt::format("is {}, expected an object with 'path' and 'name'", found(e)));
    if (e.contains("name") && e["name"].is_string()) where += fmt::format(" (\"{}\")", e["name"].get<std::string>());
    for (auto it = e.begin(); it != e.end(); ++it)
      if (!kEntryFields.count(it.key()))
        fail(where, fmt::format("unknown field '{}' (fields: {})", it.key(), field_list(kEntryFields)));
    if (!e.contains("path")) fail(where, "no field 'path' (the sequence folder)");
    ManifestSequence s;
    s.path = resolve(base_dir, string_field(e, "path", where));
    if (e.contains("name")) {
      s.name = string_field(e, "name", where);
    } else {
      s.name = s.path.filename().string();
      where += fmt::format(" (name \"{}\" from its path)", s.name);
    }
    if (!valid_name(s.name))
      fail(where, fmt::format("name \"{}\" cannot be a folder name, expected letters, digits, '.', '_' or '-' "
                              "(starting with a letter or digit)",
                              s.name));
    if (!names.insert(s.name).second)
      fail(where,
           fmt::format("name \"{}\" is used by an earlier entry; every sequence needs its own output folder", s.name));
    if (e.contains("ground_truth")) s.ground_truth = resolve(base_dir, string_field(e, "ground_truth", where));
    if (e.contains("config")) {
      const auto& o = e["config"];
      if (!o.is_object())
        fail(where, fmt::format("field 'config' is {}, expected an object of configuration fields", found(o)));
      if (o.contains("profile"))
        fail(where, "field 'config.profile': a sequence overrides fields of the base configuration, not its profile");
      s.overrides = o;
      // Overrides in the file's nesting; nulls would delete a field in a merge patch, so they are refused
      // by config_from_json's type check instead (a null is no integer, string, ...).
      nlohmann::json merged = base_json;
      std::function<void(nlohmann::json&, const nlohmann::json&)> overlay = [&](nlohmann::json& dst,
                                                                                const nlohmann::json& src) {
        for (auto it = src.begin(); it != src.end(); ++it) {
          if (it->is_object() && dst.contains(it.key()) && dst[it.key()].is_object())
            overlay(dst[it.key()], *it);
          else
            dst[it.key()] = *it;
        }
      };
      overlay(merged, o);
      s.config = train::config_from_json(merged, where + ": field 'config'");
    } else {
      s.config = base;
    }
    m.sequences.push_back(std::move(s));
  }
  return m;
}

Manifest load_manifest(const fs::path& file) {
  std::ifstream in(file);
  if (!in) throw std::runtime_error(fmt::format("{}: cannot open the manifest", file.string()));
  nlohmann::json j;
  try {
    in >> j;
  } catch (const nlohmann::json::exception& e) {
    throw std::runtime_error(fmt::format("{}: not valid JSON: {}", file.string(), e.what()));
  }
  const fs::path abs = fs::absolute(file).lexically_normal();
  return parse_manifest(j, file, abs.parent_path());
}

}  // namespace handsplat::batch
