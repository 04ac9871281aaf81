// Stable LSD radix sort of (uint key, uint value) pairs on the device (kernels/sort/radix_sort.cl),
// over only the low `key_bits` bits, in as few passes as digits of at most kMaxDigitBits allow.
// Needs no forward progress between work-groups. Partners: tests/ops/test_radix_sort.cpp.
#pragma once

#include "handsplat/cl/buffer.hpp"
#include "handsplat/ops/sort/scan.hpp"

namespace handsplat::ops {

class RadixSort {
 public:
  static constexpr int kMaxDigitBits = 11;

  // local_digit_tables: each chunk counts and scatters through a digit table in local memory (8 KiB
  // at 11-bit digits), the default; false: straight in the global table, element by element (the
  // earlier kernels, kept so bench_raster can measure the two in one run).
  explicit RadixSort(ocl::Context& ctx, bool local_digit_tables = true);
  // Sorts keys[0, n) ascending with their values, stably; results end in keys/vals. The scratch
  // buffers must hold n elements. Enqueued, not waited for.
  void sort(ocl::Queue& q, ocl::DeviceBuffer<cl_uint>& keys, ocl::DeviceBuffer<cl_uint>& vals,
            ocl::DeviceBuffer<cl_uint>& scratch_keys, ocl::DeviceBuffer<cl_uint>& scratch_vals, size_t n, int key_bits);
  // vals[i] = i.
  void iota(ocl::Queue& q, ocl::DeviceBuffer<cl_uint>& vals, size_t n);

  // Passes and digit width used for key_bits (exposed for tests and benches).
  static int passes_for(int key_bits);

 private:
  ocl::Context& ctx_;
  ExclusiveScan scan_;
  ocl::Kernel histogram_, scatter_, iota_;
  ocl::DeviceBuffer<cl_uint> hist_;   // [radix, ExclusiveScan::kChunks] digit counts per chunk, scanned in place
  ocl::DeviceBuffer<cl_uint> total_;  // [1] the scan's total (the key count)
};

}  // namespace handsplat::ops
