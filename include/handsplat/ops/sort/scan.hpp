// Exclusive prefix sum of a device uint array (kernels/sort/scan.cl): three launches, no
// inter-work-group synchronisation, deterministic. Partners: tests/ops/test_scan.cpp.
#pragma once

#include "handsplat/cl/buffer.hpp"
#include "handsplat/cl/context.hpp"
#include "handsplat/cl/queue.hpp"

namespace handsplat::ops {

class ExclusiveScan {
 public:
  static constexpr size_t kChunks = 128;  // work-items, each scanning one contiguous chunk

  explicit ExclusiveScan(ocl::Context& ctx);
  // out[i] = Σ_{k<i} in[i] for i < n (out may be in); total[0] = Σ in. Enqueued, not waited for.
  void run(ocl::Queue& q, const cl::Buffer& in, const cl::Buffer& out, size_t n, const cl::Buffer& total);

 private:
  ocl::Context& ctx_;
  ocl::Kernel sums_, offsets_, apply_;
  ocl::DeviceBuffer<cl_uint> chunk_sums_;  // [kChunks] each chunk's sum, then its exclusive offset
};

}  // namespace handsplat::ops
