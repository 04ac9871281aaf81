// Host side of the deterministic sums: at most kMaxGroups work-groups of 64, each folding a fixed
// stride of float16 vectors; partials are summed here in double. Partners: kernels/optim/reduce.cl.
#include "handsplat/ops/optim/reduce.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <stdexcept>

namespace handsplat::ops {
namespace {
constexpr size_t kGroup = 64;
constexpr size_t kMaxGroups = 128;
}  // namespace

DeviceSum::DeviceSum(ocl::Context& ctx) : ctx_(ctx) {
  const auto program = ctx.program("optim/reduce.cl", fmt::format("-DREDUCE_WG={}", kGroup));
  sum_ = ocl::Kernel(program, "reduce_sum");
  sum_squares_ = ocl::Kernel(program, "reduce_sum_squares");
  partials_.resize(ctx, kMaxGroups);
}

double DeviceSum::sum(ocl::Queue& q, const ocl::DeviceBuffer<float>& x, size_t offset, size_t n) {
  return run(sum_, q, x, offset, n);
}
double DeviceSum::sum_squares(ocl::Queue& q, const ocl::DeviceBuffer<float>& x, size_t offset, size_t n) {
  return run(sum_squares_, q, x, offset, n);
}

double DeviceSum::run(ocl::Kernel& k, ocl::Queue& q, const ocl::DeviceBuffer<float>& x, size_t offset, size_t n) {
  if (offset + n > x.size())
    throw std::invalid_argument(
        fmt::format("DeviceSum: range [{}, {}) exceeds a buffer of {} floats", offset, offset + n, x.size()));
  if (n == 0) return 0.0;
  if (n > 0xffffffffu) throw std::invalid_argument(fmt::format("DeviceSum: {} elements exceed 2^32", n));
  const size_t vecs = std::max<size_t>(n / 16, 1);
  const size_t groups = std::clamp<size_t>((vecs + kGroup - 1) / kGroup, 1, kMaxGroups);
  k.args(static_cast<cl_uint>(n), static_cast<cl_uint>(offset), x.get(), partials_.get());
  q.launch(k, cl::NDRange(groups * kGroup), cl::NDRange(kGroup));
  std::vector<float> p(groups);
  ocl::guarded([&] { q.get().enqueueReadBuffer(partials_.get(), CL_TRUE, 0, groups * sizeof(float), p.data()); });
  double s = 0.0;
  for (float v : p) s += v;
  return s;
}

}  // namespace handsplat::ops
