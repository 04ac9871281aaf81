// Deterministic device sums (kernels/optim/reduce.cl): fixed work-group partials, folded on the host
// in double. The same input always gives the same bits. Used by the losses and by tests.
// Partners: kernels/optim/reduce.cl, host/ops/optim/reduce.cpp.
#pragma once

#include "handsplat/cl/buffer.hpp"

namespace handsplat::ops {

class DeviceSum {
 public:
  explicit DeviceSum(ocl::Context& ctx);

  // Σ x[offset .. offset + n) and Σ x²; blocking (reads the partials back).
  double sum(ocl::Queue& q, const ocl::DeviceBuffer<float>& x, size_t offset, size_t n);
  double sum_squares(ocl::Queue& q, const ocl::DeviceBuffer<float>& x, size_t offset, size_t n);

 private:
  double run(ocl::Kernel& k, ocl::Queue& q, const ocl::DeviceBuffer<float>& x, size_t offset, size_t n);
  ocl::Context& ctx_;
  ocl::Kernel sum_, sum_squares_;
  ocl::DeviceBuffer<float> partials_;  // [kMaxGroups] one partial sum per work-group, added on the host
};

}  // namespace handsplat::ops
