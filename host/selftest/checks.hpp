// The selftest's checks, one function per kernel row; each generates seeded inputs, runs the
// device op and the reference, and feeds a Comparison. Defined in raster_checks.cpp,
// loss_checks.cpp and agent_checks.cpp; selftest.cpp lists and runs them.
#pragma once

#include <chrono>

#include "comparison.hpp"
#include "handsplat/cl/queue.hpp"

namespace handsplat::selftest {

struct CheckContext {
  ocl::Context& ctx;
  ocl::Queue& queue;
  bool quick;
  CheckResult& row;
  Comparison& compare;

  // Runs f and adds its wall time to the row's device time (the queue is finished inside f by its
  // read-backs).
  template <class F>
  auto device(F&& f) {
    const auto t0 = std::chrono::steady_clock::now();
    struct Add {
      CheckResult& r;
      std::chrono::steady_clock::time_point t0;
      ~Add() {
        r.device_ms += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
      }
    } add{row, t0};
    return f();
  }
};

void check_raster_forward(CheckContext& c);
void check_raster_backward(CheckContext& c);
void check_tile_sort(CheckContext& c);
void check_ssim(CheckContext& c);
void check_mask_loss(CheckContext& c);
void check_lpips(CheckContext& c);
void check_pose(CheckContext& c);
void check_adam(CheckContext& c);

}  // namespace handsplat::selftest
