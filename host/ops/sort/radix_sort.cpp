// Host wrapper of kernels/sort/radix_sort.cl.
#include "handsplat/ops/sort/radix_sort.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <stdexcept>
#include <utility>

namespace handsplat::ops {

namespace {
std::string sort_options(bool local_digit_tables) {
  return local_digit_tables ? fmt::format("-DDIGIT_TABLE_LOCAL -DMAX_RADIX={}", 1 << RadixSort::kMaxDigitBits) : "";
}
}  // namespace

RadixSort::RadixSort(ocl::Context& ctx, bool local_digit_tables)
    : ctx_(ctx),
      scan_(ctx),
      histogram_(ctx.program("sort/radix_sort.cl", sort_options(local_digit_tables)), "radix_histogram"),
      scatter_(ctx.program("sort/radix_sort.cl", sort_options(local_digit_tables)), "radix_scatter"),
      iota_(ctx.program("sort/radix_sort.cl", sort_options(local_digit_tables)), "iota"),
      hist_(ctx, (size_t{1} << kMaxDigitBits) * ExclusiveScan::kChunks),
      total_(ctx, 1) {}

int RadixSort::passes_for(int key_bits) { return key_bits <= 0 ? 0 : (key_bits + kMaxDigitBits - 1) / kMaxDigitBits; }

void RadixSort::iota(ocl::Queue& q, ocl::DeviceBuffer<cl_uint>& vals, size_t n) {
  iota_.args(static_cast<cl_uint>(n), vals.get());
  q.launch(iota_, cl::NDRange(ocl::round_up(n, 64)), cl::NDRange(64));
}

void RadixSort::sort(ocl::Queue& q, ocl::DeviceBuffer<cl_uint>& keys, ocl::DeviceBuffer<cl_uint>& vals,
                     ocl::DeviceBuffer<cl_uint>& scratch_keys, ocl::DeviceBuffer<cl_uint>& scratch_vals, size_t n,
                     int key_bits) {
  if (key_bits < 0 || key_bits > 32)
    throw std::invalid_argument(fmt::format("RadixSort: key_bits {} not in [0, 32]", key_bits));
  if (keys.size() < n || vals.size() < n || scratch_keys.size() < n || scratch_vals.size() < n)
    throw std::length_error(fmt::format("RadixSort: buffers hold {}/{}/{}/{} elements, expected n = {}", keys.size(),
                                        vals.size(), scratch_keys.size(), scratch_vals.size(), n));
  if (n <= 1) return;
  const int passes = passes_for(key_bits);
  if (passes == 0) return;
  const int digit = (key_bits + passes - 1) / passes;
  const cl_uint radix = 1u << digit;
  // The digit table holds radix x chunks counts that every pass zeroes, scans and consumes whatever
  // n is: in 128 chunks a sort of two keys walks 262k entries a pass (seconds under Oclgrind), so
  // small sorts use fewer chunks of at least kMinChunk keys.
  constexpr size_t kMinChunk = 256;
  const size_t chunks = std::clamp<size_t>((n + kMinChunk - 1) / kMinChunk, 1, ExclusiveScan::kChunks);
  const cl_uint chunk = static_cast<cl_uint>((n + chunks - 1) / chunks);
  const cl_uint nn = static_cast<cl_uint>(n);
  const cl::Buffer* src_k = &keys.get();
  const cl::Buffer* src_v = &vals.get();
  const cl::Buffer* dst_k = &scratch_keys.get();
  const cl::Buffer* dst_v = &scratch_vals.get();
  for (int p = 0; p < passes; ++p) {
    const cl_uint shift = static_cast<cl_uint>(p * digit);
    histogram_.args(nn, chunk, shift, radix, *src_k, hist_.get());
    q.launch(histogram_, cl::NDRange(chunks), cl::NDRange(1));
    scan_.run(q, hist_.get(), hist_.get(), radix * chunks, total_.get());
    scatter_.args(nn, chunk, shift, radix, *src_k, *src_v, hist_.get(), *dst_k, *dst_v);
    q.launch(scatter_, cl::NDRange(chunks), cl::NDRange(1));
    std::swap(src_k, dst_k);
    std::swap(src_v, dst_v);
  }
  if (passes % 2 == 1) {
    // Results sit in the scratch pair: swap the handles instead of copying.
    std::swap(keys, scratch_keys);
    std::swap(vals, scratch_vals);
  }
}

}  // namespace handsplat::ops
