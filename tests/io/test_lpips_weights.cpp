// The LPIPS weights folder (io/lpips_weights.hpp): round trip, the disabled-term warning, every
// validation error naming file and field, and tools/convert_lpips.py end to end on .npz inputs
// laid out like torchvision's VGG16 and LPIPS's vgg.pth (run with /usr/bin/python3 + numpy).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <limits>

#include "handsplat/io/lpips_weights.hpp"
#include "handsplat/io/npy.hpp"
#include "handsplat/ref/nn/vgg.hpp"
#include "support/skip.hpp"
#include "support/temp_dir.hpp"

namespace handsplat {
namespace {

namespace fs = std::filesystem;
namespace rn = ref::nn;

vgg::VggConfig small() {
  vgg::VggConfig c;
  c.blocks = {{2, 3}, {4}, {2, 2}};
  return c;
}

// A fresh subfolder of this process's temporary folder, which is removed at exit.
fs::path fresh_dir(const std::string& name) {
  static const handsplat::test::TempDir root("test-lpips");
  const fs::path d = root.path() / name;
  fs::remove_all(d);
  return d;
}

std::string load_error(const fs::path& dir) {
  try {
    io::load_lpips_weights(dir);
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "(no error)";
}

void write_text(const fs::path& p, const std::string& s) { std::ofstream(p) << s; }

TEST(LpipsWeights, RoundTrip) {
  const fs::path d = fresh_dir("rt");
  const vgg::LpipsWeights w = rn::random_lpips_weights(small(), 4);
  io::save_lpips_weights(d, w);
  EXPECT_TRUE(fs::exists(d / "conv1_2.weight.npy"));
  EXPECT_TRUE(fs::exists(d / "conv3_2.bias.npy"));
  EXPECT_TRUE(fs::exists(d / "lin2.npy"));
  const vgg::LpipsWeights r = io::load_lpips_weights(d);
  EXPECT_EQ(r.config.blocks, w.config.blocks);
  ASSERT_EQ(r.convs.size(), w.convs.size());
  for (size_t k = 0; k < w.convs.size(); ++k) {
    EXPECT_EQ(r.convs[k].weight, w.convs[k].weight) << k;
    EXPECT_EQ(r.convs[k].bias, w.convs[k].bias) << k;
  }
  EXPECT_EQ(r.lins, w.lins);
  fs::remove_all(d);
}

TEST(LpipsWeights, MissingFolderDisablesWithOneWarning) {
  ::unsetenv(io::kLpipsWeightsEnv);
  const auto none = io::find_lpips_weights();
  EXPECT_FALSE(none.weights);
  EXPECT_NE(none.warning.find("LPIPS perceptual loss disabled"), std::string::npos);
  EXPECT_NE(none.warning.find("HANDSPLAT_LPIPS_WEIGHTS"), std::string::npos);
  EXPECT_NE(none.warning.find("tools/convert_lpips.py"), std::string::npos);

  const fs::path d = fresh_dir("missing");
  const auto missing = io::find_lpips_weights(d);
  EXPECT_FALSE(missing.weights);
  EXPECT_NE(missing.warning.find((d / "lpips.json").string()), std::string::npos) << missing.warning;

  io::save_lpips_weights(d, rn::random_lpips_weights(small(), 1));
  ::setenv(io::kLpipsWeightsEnv, d.c_str(), 1);
  const auto found = io::find_lpips_weights();
  ::unsetenv(io::kLpipsWeightsEnv);
  ASSERT_TRUE(found.weights);
  EXPECT_TRUE(found.warning.empty());
  EXPECT_EQ(found.weights->config.blocks, small().blocks);

  write_text(d / "lpips.json", "{ broken");
  EXPECT_THROW(io::find_lpips_weights(d), std::runtime_error);  // present but malformed: an error, not a warning
  fs::remove_all(d);
}

TEST(LpipsWeights, ErrorsNameFileFieldAndExpectation) {
  const fs::path d = fresh_dir("err");
  const vgg::LpipsWeights w = rn::random_lpips_weights(small(), 2);
  io::save_lpips_weights(d, w);

  // A weight of the wrong shape.
  std::vector<float> junk(3 * 2 * 9, 0.f);
  io::write_npy(d / "conv1_2.weight.npy", {3, 2, 9}, std::span<const float>(junk));
  std::string e = load_error(d);
  EXPECT_NE(e.find("conv1_2.weight.npy"), std::string::npos) << e;
  EXPECT_NE(e.find("(3, 2, 3, 3)"), std::string::npos) << e;
  io::save_lpips_weights(d, w);

  // A negative lin weight.
  std::vector<float> lin = w.lins[1];
  lin[2] = -1.f;
  io::write_npy(d / "lin1.npy", {4}, std::span<const float>(lin));
  e = load_error(d);
  EXPECT_NE(e.find("lin1.npy"), std::string::npos) << e;
  EXPECT_NE(e.find("non-negative"), std::string::npos) << e;
  io::save_lpips_weights(d, w);

  // NaN in a bias.
  std::vector<float> bias = w.convs[0].bias;
  bias[1] = std::numeric_limits<float>::quiet_NaN();
  io::write_npy(d / "conv1_1.bias.npy", {2}, std::span<const float>(bias));
  e = load_error(d);
  EXPECT_NE(e.find("conv1_1.bias.npy"), std::string::npos) << e;
  io::save_lpips_weights(d, w);

  // A missing array.
  fs::remove(d / "conv3_1.bias.npy");
  e = load_error(d);
  EXPECT_NE(e.find("conv3_1.bias.npy: missing"), std::string::npos) << e;
  io::save_lpips_weights(d, w);

  // Header fields.
  write_text(d / "lpips.json", R"({"format": "other", "version": 1, "blocks": [[2]]})");
  e = load_error(d);
  EXPECT_NE(e.find("lpips.json: field 'format'"), std::string::npos) << e;
  write_text(d / "lpips.json", R"({"format": "handsplat-lpips", "version": 2, "blocks": [[2]]})");
  EXPECT_NE(load_error(d).find("field 'version': found 2, expected 1"), std::string::npos) << load_error(d);
  write_text(d / "lpips.json", R"({"format": "handsplat-lpips", "version": 1, "blocks": [[2, -3]]})");
  EXPECT_NE(load_error(d).find("field 'blocks[0]'"), std::string::npos) << load_error(d);
  write_text(d / "lpips.json", R"({"format": "handsplat-lpips", "version": 1, "blocks": []})");
  EXPECT_NE(load_error(d).find("field 'blocks'"), std::string::npos) << load_error(d);
  write_text(d / "lpips.json", "[1, 2");
  EXPECT_NE(load_error(d).find("not valid JSON"), std::string::npos) << load_error(d);
  EXPECT_NE(load_error(fresh_dir("none")).find("cannot open"), std::string::npos);
  fs::remove_all(d);
}

// torchvision vgg16().features: conv indices 0,2 | 5,7 | 10,12,14 | 17,19,21 | 24,26,28 (pools at 4, 9, 16, 23, 30).
constexpr const char* kMakeInputs = R"PY(
import sys, numpy as np
out = sys.argv[1]
widths = [[3, 4], [5, 5], [6, 6, 6], [4, 4, 4], [3, 3, 3]]
idx = [[0, 2], [5, 7], [10, 12, 14], [17, 19, 21], [24, 26, 28]]
state, cin, k = {}, 3, 0
for block, ids in zip(widths, idx):
    for cout, i in zip(block, ids):
        n = cout * cin * 9
        state[f"features.{i}.weight"] = (np.arange(n, dtype=np.float32) * 1e-3 + k).reshape(cout, cin, 3, 3)
        state[f"features.{i}.bias"] = np.full(cout, -k, dtype=np.float32)
        cin, k = cout, k + 1
state["classifier.0.weight"] = np.zeros((2, 2), np.float32)  # ignored, as in the real state dict
np.savez(out + "/vgg16.npz", **state)
lins = {f"lin{b}.model.1.weight": np.full((1, block[-1], 1, 1), 0.1 * (b + 1), np.float32) for b, block in enumerate(widths)}
np.savez(out + "/vgg_lin.npz", **lins)
np.savez(out + "/bad_lin.npz", **{"lin0.model.1.weight": -np.ones((1, 4, 1, 1), np.float32)})
)PY";

TEST(LpipsWeights, ConverterWritesWhatTheLoaderReads) {
  const char* src = std::getenv("HANDSPLAT_SOURCE_DIR");
  if (!src || !fs::exists("/usr/bin/python3") || std::system("/usr/bin/python3 -c 'import numpy' 2>/dev/null") != 0)
    HANDSPLAT_SKIP_MISSING_TOOL("needs HANDSPLAT_SOURCE_DIR and /usr/bin/python3 with numpy");
  const fs::path d = fresh_dir("conv");
  fs::create_directories(d);
  write_text(d / "make.py", kMakeInputs);
  ASSERT_EQ(std::system(("/usr/bin/python3 " + (d / "make.py").string() + " " + d.string()).c_str()), 0);
  const std::string tool = "/usr/bin/python3 " + (fs::path(src) / "tools/convert_lpips.py").string();
  const std::string run = tool + " --vgg " + (d / "vgg16.npz").string() + " --lin " + (d / "vgg_lin.npz").string() +
                          " --out " + (d / "out").string() + " > " + (d / "log.txt").string() + " 2>&1";
  ASSERT_EQ(std::system(run.c_str()), 0);

  const vgg::LpipsWeights w = io::load_lpips_weights(d / "out");
  const std::vector<std::vector<int>> want = {{3, 4}, {5, 5}, {6, 6, 6}, {4, 4, 4}, {3, 3, 3}};
  EXPECT_EQ(w.config.blocks, want);
  ASSERT_EQ(w.convs.size(), 13u);
  for (size_t k = 0; k < w.convs.size(); ++k) {
    const auto& p = w.convs[k];
    for (size_t m : {size_t{0}, p.weight.size() / 2, p.weight.size() - 1})
      EXPECT_FLOAT_EQ(p.weight[m], static_cast<float>(m) * 1e-3f + static_cast<float>(k)) << "conv " << k << " " << m;
    EXPECT_EQ(p.bias.front(), -static_cast<float>(k));
  }
  for (size_t b = 0; b < 5; ++b) EXPECT_FLOAT_EQ(w.lins[b][0], 0.1f * static_cast<float>(b + 1));

  // Negative lin weights and too few blocks are refused by the converter with a message.
  const std::string bad = tool + " --vgg " + (d / "vgg16.npz").string() + " --lin " + (d / "bad_lin.npz").string() +
                          " --out " + (d / "bad").string() + " > " + (d / "bad.txt").string() + " 2>&1";
  EXPECT_NE(std::system(bad.c_str()), 0);
  std::ifstream f(d / "bad.txt");
  const std::string msg((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  EXPECT_NE(msg.find("lin0: weights must be finite and non-negative"), std::string::npos) << msg;
  EXPECT_FALSE(fs::exists(d / "bad" / "lpips.json"));
  fs::remove_all(d);
}

}  // namespace
}  // namespace handsplat
