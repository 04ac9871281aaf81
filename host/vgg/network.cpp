// The LPIPS-VGG description's checks (include/handsplat/vgg/network.hpp): a weight set read from a
// file or built by hand is validated once, before any layer sees it.
#include "handsplat/vgg/network.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

namespace handsplat::vgg {

namespace {

[[noreturn]] void fail(const std::string& what) { throw std::invalid_argument("LPIPS/VGG: " + what); }

void check_size(const char* name, size_t got, size_t want) {
  if (got != want)
    fail(std::string(name) + " has " + std::to_string(got) + " values, expected " + std::to_string(want));
}

}  // namespace

VggConfig VggConfig::vgg16() {
  VggConfig c;
  c.blocks = {{64, 64}, {128, 128}, {256, 256, 256}, {512, 512, 512}, {512, 512, 512}};
  return c;
}

int VggConfig::conv_count() const {
  int n = 0;
  for (const auto& b : blocks) n += static_cast<int>(b.size());
  return n;
}

void VggConfig::validate() const {
  if (in_channels != 3) fail("in_channels is " + std::to_string(in_channels) + ", expected 3 (RGB)");
  if (blocks.empty()) fail("no blocks");
  for (size_t b = 0; b < blocks.size(); ++b) {
    if (blocks[b].empty()) fail("block " + std::to_string(b) + " has no convolutions");
    for (int c : blocks[b])
      if (c <= 0) fail("block " + std::to_string(b) + " has a convolution with " + std::to_string(c) + " channels");
  }
}

void LpipsWeights::validate() const {
  config.validate();
  if (static_cast<int>(convs.size()) != config.conv_count())
    fail("has " + std::to_string(convs.size()) + " convolutions, expected " + std::to_string(config.conv_count()));
  if (lins.size() != config.blocks.size())
    fail("has " + std::to_string(lins.size()) + " lin layers, expected " + std::to_string(config.blocks.size()));
  int cin = config.in_channels;
  size_t k = 0;
  for (size_t b = 0; b < config.blocks.size(); ++b) {
    for (int cout : config.blocks[b]) {
      const ConvParams& p = convs[k];
      const std::string name = "conv " + std::to_string(k);
      if (p.cin != cin || p.cout != cout)
        fail(name + " is " + std::to_string(p.cout) + "x" + std::to_string(p.cin) + ", expected " +
             std::to_string(cout) + "x" + std::to_string(cin));
      check_size((name + " weight").c_str(), p.weight.size(), static_cast<size_t>(cout) * cin * 9);
      check_size((name + " bias").c_str(), p.bias.size(), static_cast<size_t>(cout));
      for (float v : p.weight)
        if (!std::isfinite(v)) fail(name + " weight has a non-finite value");
      for (float v : p.bias)
        if (!std::isfinite(v)) fail(name + " bias has a non-finite value");
      cin = cout;
      ++k;
    }
    check_size(("lin " + std::to_string(b)).c_str(), lins[b].size(), static_cast<size_t>(cin));
    for (float v : lins[b])
      if (!(v >= 0.f) || !std::isfinite(v)) fail("lin " + std::to_string(b) + " has a negative or non-finite weight");
  }
}

}  // namespace handsplat::vgg
