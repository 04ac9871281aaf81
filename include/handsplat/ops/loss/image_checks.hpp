// Size checks shared by the image losses: every buffer must hold its planes of H·W floats, and the
// message names the op, the buffer, what was found and what was expected. Partners: host/ops/loss/*.cpp.
#pragma once

#include <fmt/format.h>

#include <initializer_list>
#include <stdexcept>

#include "handsplat/cl/buffer.hpp"

namespace handsplat::ops {

struct ImageArg {
  const char* name;
  const ocl::DeviceBuffer<float>* buffer;
  bool per_channel;  // [C, H, W] when true, [H, W] otherwise
};

inline void check_image(const char* op, int channels, int height, int width, std::initializer_list<ImageArg> args) {
  if (channels < 1 || height < 0 || width < 0)
    throw std::invalid_argument(
        fmt::format("{}: image shape C={} H={} W={}, expected C >= 1 and H, W >= 0", op, channels, height, width));
  const size_t P = static_cast<size_t>(height) * width;
  for (const auto& a : args) {
    const size_t want = a.per_channel ? P * channels : P;
    if (a.buffer->size() != want)
      throw std::invalid_argument(fmt::format("{}: {} has {} floats, expected {} = {}", op, a.name, a.buffer->size(),
                                              a.per_channel ? "C*H*W" : "H*W", want));
  }
}

}  // namespace handsplat::ops
