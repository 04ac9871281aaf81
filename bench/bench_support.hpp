// Shared bench helpers: one context per binary, device-time measurement from profiling events, and
// the smoke switch (HANDSPLAT_BENCH_SMOKE=1 keeps sizes tiny so CTest can run every binary).
#pragma once

#include <benchmark/benchmark.h>

#include <cstdlib>
#include <memory>

#include "handsplat/cl/context.hpp"
#include "handsplat/cl/profiler.hpp"
#include "handsplat/cl/queue.hpp"

namespace handsplat::bench {

inline bool smoke() {
  const char* v = std::getenv("HANDSPLAT_BENCH_SMOKE");
  return v && *v && *v != '0';
}

inline ocl::Context& context() {
  static std::unique_ptr<ocl::Context> ctx = std::make_unique<ocl::Context>();
  return *ctx;
}

inline void label_device(benchmark::State& state) { state.SetLabel(context().info().name); }

}  // namespace handsplat::bench
