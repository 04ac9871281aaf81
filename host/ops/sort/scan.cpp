// Host wrapper of kernels/sort/scan.cl.
#include "handsplat/ops/sort/scan.hpp"

namespace handsplat::ops {

ExclusiveScan::ExclusiveScan(ocl::Context& ctx)
    : ctx_(ctx),
      sums_(ctx.program("sort/scan.cl"), "scan_chunk_sums"),
      offsets_(ctx.program("sort/scan.cl"), "scan_chunk_offsets"),
      apply_(ctx.program("sort/scan.cl"), "scan_apply"),
      chunk_sums_(ctx, kChunks) {}

void ExclusiveScan::run(ocl::Queue& q, const cl::Buffer& in, const cl::Buffer& out, size_t n, const cl::Buffer& total) {
  const cl_uint chunk = static_cast<cl_uint>((n + kChunks - 1) / kChunks);
  const cl_uint nn = static_cast<cl_uint>(n);
  sums_.args(nn, chunk, in, chunk_sums_.get());
  q.launch(sums_, cl::NDRange(kChunks), cl::NDRange(1));
  offsets_.args(static_cast<cl_uint>(kChunks), chunk_sums_.get(), total);
  q.launch(offsets_, cl::NDRange(1), cl::NDRange(1));
  apply_.args(nn, chunk, in, chunk_sums_.get(), out);
  q.launch(apply_, cl::NDRange(kChunks), cl::NDRange(1));
}

}  // namespace handsplat::ops
