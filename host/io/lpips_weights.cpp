// Reader and writer of the LPIPS-VGG weights folder (io/lpips_weights.hpp, docs/lpips.md); the
// writer mirrors tools/convert_lpips.py, tested against it in tests/io/test_lpips_weights.cpp.
#include "handsplat/io/lpips_weights.hpp"

#include <fmt/format.h>

#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "handsplat/io/atomic_file.hpp"
#include "handsplat/io/npy.hpp"

namespace handsplat::io {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

[[noreturn]] void fail(const fs::path& file, const std::string& field, const std::string& what) {
  throw std::runtime_error(fmt::format("{}: field '{}': {}", file.string(), field, what));
}

std::vector<float> read_array(const fs::path& dir, const std::string& name, const std::vector<int64_t>& shape) {
  const fs::path file = dir / name;
  if (!fs::exists(file))
    throw std::runtime_error(fmt::format("{}: missing (named by {})", file.string(), kLpipsHeader));
  const NpyArray a = read_npy(file);
  a.require_shape(shape, name);
  if (a.dtype != NpyDtype::kFloat32 && a.dtype != NpyDtype::kFloat64)
    throw std::runtime_error(
        fmt::format("{}: dtype {}, expected float32 or float64", file.string(), npy_dtype_name(a.dtype)));
  try {
    return a.to_float();
  } catch (const std::exception& e) {
    throw std::runtime_error(fmt::format("{}: {}", file.string(), e.what()));
  }
}

}  // namespace

std::string lpips_conv_file(int block, int conv, const char* part) {
  return fmt::format("conv{}_{}.{}.npy", block + 1, conv + 1, part);
}
std::string lpips_lin_file(int block) { return fmt::format("lin{}.npy", block); }

vgg::LpipsWeights load_lpips_weights(const fs::path& dir) {
  const fs::path header = dir / kLpipsHeader;
  std::ifstream f(header);
  if (!f) throw std::runtime_error(fmt::format("{}: cannot open", header.string()));
  json j;
  try {
    j = json::parse(f);
  } catch (const json::exception& e) {
    throw std::runtime_error(fmt::format("{}: not valid JSON ({})", header.string(), e.what()));
  }
  if (!j.is_object()) fail(header, "(root)", "expected a JSON object");
  if (!j.contains("format") || j["format"] != "handsplat-lpips")
    fail(header, "format", fmt::format("found {}, expected \"handsplat-lpips\"", j.value("format", json()).dump()));
  if (!j.contains("version") || j["version"] != 1)
    fail(header, "version", fmt::format("found {}, expected 1", j.value("version", json()).dump()));
  if (!j.contains("blocks") || !j["blocks"].is_array() || j["blocks"].empty())
    fail(header, "blocks", "expected a non-empty array of arrays of channel counts");

  vgg::LpipsWeights w;
  for (size_t b = 0; b < j["blocks"].size(); ++b) {
    const json& blk = j["blocks"][b];
    const std::string field = fmt::format("blocks[{}]", b);
    if (!blk.is_array() || blk.empty())
      fail(header, field, fmt::format("found {}, expected a non-empty array", blk.dump()));
    std::vector<int> widths;
    for (const json& c : blk) {
      if (!c.is_number_integer() || c.get<int64_t>() <= 0 || c.get<int64_t>() > 65536)
        fail(header, field, fmt::format("found channel count {}, expected a positive integer", c.dump()));
      widths.push_back(c.get<int>());
    }
    w.config.blocks.push_back(std::move(widths));
  }

  int cin = w.config.in_channels;
  for (size_t b = 0; b < w.config.blocks.size(); ++b) {
    for (size_t k = 0; k < w.config.blocks[b].size(); ++k) {
      vgg::ConvParams p;
      p.cin = cin;
      p.cout = w.config.blocks[b][k];
      p.weight =
          read_array(dir, lpips_conv_file(static_cast<int>(b), static_cast<int>(k), "weight"), {p.cout, p.cin, 3, 3});
      p.bias = read_array(dir, lpips_conv_file(static_cast<int>(b), static_cast<int>(k), "bias"), {p.cout});
      cin = p.cout;
      w.convs.push_back(std::move(p));
    }
    const std::string name = lpips_lin_file(static_cast<int>(b));
    std::vector<float> lin = read_array(dir, name, {cin});
    for (size_t i = 0; i < lin.size(); ++i)
      if (!(lin[i] >= 0.f))
        throw std::runtime_error(
            fmt::format("{}: element {} is {}, expected a non-negative weight", (dir / name).string(), i, lin[i]));
    w.lins.push_back(std::move(lin));
  }
  w.validate();
  return w;
}

void save_lpips_weights(const fs::path& dir, const vgg::LpipsWeights& w) {
  w.validate();
  fs::create_directories(dir);
  size_t k = 0;
  for (size_t b = 0; b < w.config.blocks.size(); ++b) {
    for (size_t j = 0; j < w.config.blocks[b].size(); ++j, ++k) {
      const auto& p = w.convs[k];
      write_npy(dir / lpips_conv_file(static_cast<int>(b), static_cast<int>(j), "weight"), {p.cout, p.cin, 3, 3},
                std::span<const float>(p.weight));
      write_npy(dir / lpips_conv_file(static_cast<int>(b), static_cast<int>(j), "bias"), {p.cout},
                std::span<const float>(p.bias));
    }
    write_npy(dir / lpips_lin_file(static_cast<int>(b)), {static_cast<int64_t>(w.lins[b].size())},
              std::span<const float>(w.lins[b]));
  }
  json j = {
      {"format", "handsplat-lpips"}, {"version", 1}, {"net", "vgg"}, {"lpips", "0.1"}, {"blocks", w.config.blocks}};
  write_file_atomically(dir / kLpipsHeader, j.dump(2) + "\n");
}

LpipsWeightsLookup find_lpips_weights(const fs::path& dir_in) {
  LpipsWeightsLookup r;
  fs::path dir = dir_in;
  if (dir.empty()) {
    const char* env = std::getenv(kLpipsWeightsEnv);
    if (env && *env) dir = env;
  }
  const std::string howto =
      "write one with tools/convert_lpips.py from torchvision's vgg16-397923af.pth and LPIPS v0.1 vgg.pth "
      "(docs/lpips.md)";
  if (dir.empty()) {
    r.warning = fmt::format("LPIPS perceptual loss disabled: no weights folder given and {} is unset; {}",
                            kLpipsWeightsEnv, howto);
    return r;
  }
  r.source = dir;
  if (!fs::exists(dir / kLpipsHeader)) {
    r.warning = fmt::format("LPIPS perceptual loss disabled: {} not found; {}", (dir / kLpipsHeader).string(), howto);
    return r;
  }
  r.weights = load_lpips_weights(dir);
  return r;
}

}  // namespace handsplat::io
