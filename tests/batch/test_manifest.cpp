// The batch manifest: relative paths against the manifest's folder, default names, per-sequence
// overrides over the base configuration, and every kind of bad input failing with the file, the entry
// and the field in its message. No device.
#include <gtest/gtest.h>

#include <fstream>

#include "handsplat/batch/manifest.hpp"
#include "support/error_of.hpp"
#include "support/temp_dir.hpp"

namespace handsplat::test {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

batch::Manifest parse(const json& j) { return batch::parse_manifest(j, "sets/m.json", "/data/sets"); }

// The message parse(j) throws.
std::string manifest_error(const json& j) {
  return error_of([&] { parse(j); });
}

json valid() {
  return json::parse(R"({"format": "handsplat-manifest", "version": 1, "output": "../runs/test", "profile": "fast",
    "sequences": [{"name": "s1", "path": "seq/one"},
                  {"path": "/abs/two", "ground_truth": "gt/two", "config": {"single": {"iterations": 7}, "seed": 3}}]})");
}

TEST(Manifest, ResolvesPathsNamesAndOverrides) {
  const auto m = parse(valid());
  EXPECT_EQ(m.output, fs::path("/data/runs/test"));
  EXPECT_EQ(m.base, "profile fast");
  ASSERT_EQ(m.sequences.size(), 2u);
  EXPECT_EQ(m.sequences[0].name, "s1");
  EXPECT_EQ(m.sequences[0].path, fs::path("/data/sets/seq/one"));
  EXPECT_TRUE(m.sequences[0].ground_truth.empty());
  EXPECT_EQ(m.sequences[1].name, "two");  // from its path
  EXPECT_EQ(m.sequences[1].path, fs::path("/abs/two"));
  EXPECT_EQ(m.sequences[1].ground_truth, fs::path("/data/sets/gt/two"));

  // The first keeps the profile; the second changes exactly the two fields it names.
  const json fast = train::to_json(train::profile_config("fast"));
  EXPECT_EQ(train::to_json(m.sequences[0].config), fast);
  const json diff = json::diff(fast, train::to_json(m.sequences[1].config));
  ASSERT_EQ(diff.size(), 2u) << diff.dump();
  EXPECT_EQ(m.sequences[1].config.single.iterations, 7);
  EXPECT_EQ(m.sequences[1].config.seed, 3u);
  EXPECT_EQ(m.sequences[1].config.joint.iterations, train::profile_config("fast").joint.iterations);
}

TEST(Manifest, BaseFromAFileOrAnInlineObject) {
  TempDir dir("manifest-base");
  std::ofstream(dir.path() / "short.json") << R"({"profile": "fast", "single": {"iterations": 11}})";
  std::ofstream(dir.path() / "m.json")
      << R"({"config": "short.json", "sequences": [{"name": "a", "path": "a", "config": {"joint": {"iterations": 2}}}]})";
  const auto m = batch::load_manifest(dir.path() / "m.json");
  EXPECT_EQ(m.sequences[0].path, fs::absolute(dir.path() / "a").lexically_normal());
  EXPECT_EQ(m.sequences[0].config.single.iterations, 11);  // the file's
  EXPECT_EQ(m.sequences[0].config.joint.iterations, 2);    // the entry's
  EXPECT_TRUE(m.output.empty());

  json inline_base = valid();
  inline_base.erase("profile");
  inline_base["config"] = {{"profile", "released"}, {"joint", {{"iterations", 9}}}};
  const auto n = parse(inline_base);
  EXPECT_EQ(n.base, "inline config");
  EXPECT_EQ(n.sequences[0].config.profile, "released");
  EXPECT_EQ(n.sequences[0].config.joint.iterations, 9);
  EXPECT_EQ(n.sequences[1].config.joint.iterations, 9);
}

TEST(Manifest, BadInputNamesFileEntryAndField) {
  auto with = [](const std::function<void(json&)>& change) {
    json j = valid();
    change(j);
    return j;
  };
  struct Case {
    json manifest;
    std::vector<std::string> expected;  // each must appear in the message
  };
  const std::vector<Case> cases = {
      {with([](json& j) { j["sequence"] = json::array(); }), {"sets/m.json", "unknown field 'sequence'"}},
      {with([](json& j) { j["version"] = 2; }), {"sets/m.json", "field 'version' is 2", "expected 1"}},
      {with([](json& j) { j.erase("profile"); }), {"sets/m.json", "no base configuration"}},
      {with([](json& j) { j["config"] = "x.json"; }), {"either 'profile' or 'config'"}},
      {with([](json& j) { j["profile"] = "quick"; }), {"field 'profile'", "unknown profile 'quick'"}},
      {with([](json& j) { j["sequences"] = json::array(); }), {"field 'sequences'", "non-empty array"}},
      {with([](json& j) { j["sequences"][0].erase("path"); }),
       {"sets/m.json: sequences[0] (\"s1\")", "no field 'path'"}},
      {with([](json& j) { j["sequences"][0]["path"] = 5; }), {"sequences[0] (\"s1\")", "field 'path' is 5 (number)"}},
      {with([](json& j) { j["sequences"][0]["gt"] = "x"; }),
       {"sequences[0] (\"s1\")", "unknown field 'gt'", "ground_truth"}},
      {with([](json& j) { j["sequences"][0]["name"] = "../up"; }),
       {"sequences[0]", "name \"../up\" cannot be a folder name"}},
      {with([](json& j) { j["sequences"][1]["name"] = "s1"; }), {"sequences[1] (\"s1\")", "used by an earlier entry"}},
      {with([](json& j) { j["sequences"][1]["config"]["single"]["iteratons"] = 3; }),
       {"sets/m.json: sequences[1] (name \"two\" from its path): field 'config'", "unknown field 'single.iteratons'"}},
      {with([](json& j) { j["sequences"][1]["config"]["single"]["iterations"] = "many"; }),
       {"sequences[1]", "field 'single.iterations' is \"many\" (string), expected an integer"}},
      {with([](json& j) { j["sequences"][1]["config"]["single"]["iterations"] = -1; }),
       {"sequences[1]", "'single.iterations' is -1, expected >= 0"}},
      {with([](json& j) { j["sequences"][1]["config"]["profile"] = "paper"; }), {"sequences[1]", "'config.profile'"}},
      {with([](json& j) { j["sequences"][1]["config"] = 4; }), {"sequences[1]", "field 'config' is 4"}},
  };
  for (const auto& c : cases) {
    const std::string e = manifest_error(c.manifest);
    for (const auto& want : c.expected) EXPECT_NE(e.find(want), std::string::npos) << "want '" << want << "' in: " << e;
  }
}

TEST(Manifest, UnreadableFiles) {
  TempDir dir("manifest-files");
  std::ofstream(dir.path() / "broken.json") << "{\"sequences\": [";
  try {
    batch::load_manifest(dir.path() / "broken.json");
    FAIL() << "expected an error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("broken.json: not valid JSON"), std::string::npos) << e.what();
  }
  std::ofstream(dir.path() / "m.json") << R"({"config": "missing.json", "sequences": [{"path": "a"}]})";
  try {
    batch::load_manifest(dir.path() / "m.json");
    FAIL() << "expected an error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("field 'config'"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("missing.json is not a file"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace handsplat::test
