// A device opened once per test executable and shared by its suites (opening PoCL and compiling
// kernels dominates small tests). HANDSPLAT_DEVICE picks the device as everywhere else.
#pragma once

#include <gtest/gtest.h>

#include <memory>

#include "handsplat/cl/context.hpp"
#include "handsplat/cl/profiler.hpp"
#include "handsplat/cl/queue.hpp"

namespace handsplat::test {

inline ocl::Context& shared_context() {
  static std::unique_ptr<ocl::Context> ctx = std::make_unique<ocl::Context>();
  return *ctx;
}

class ClTest : public ::testing::Test {
 protected:
  ClTest() : ctx_(shared_context()), queue_(ctx_.make_queue()) {}
  ocl::Context& ctx_;
  ocl::Queue queue_;
};

}  // namespace handsplat::test
