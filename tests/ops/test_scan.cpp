// ExclusiveScan against a CPU prefix sum at sizes around the chunking (0, 1, chunk edges, ragged).
#include <gtest/gtest.h>

#include <numeric>
#include <random>

#include "handsplat/ops/sort/scan.hpp"
#include "support/cl_fixture.hpp"

namespace handsplat::test {
namespace {

class Scan : public ClTest {};

TEST_F(Scan, MatchesCpuPrefixSum) {
  ops::ExclusiveScan scan(ctx_);
  std::mt19937 rng(3);
  std::uniform_int_distribution<cl_uint> u(0, 1000);
  const size_t k = ops::ExclusiveScan::kChunks;
  for (size_t n : {size_t{0}, size_t{1}, size_t{2}, k - 1, k, k + 1, 7 * k + 3, size_t{100003}}) {
    std::vector<cl_uint> in(n);
    for (auto& v : in) v = u(rng);
    std::vector<cl_uint> want(n);
    std::exclusive_scan(in.begin(), in.end(), want.begin(), cl_uint{0});
    const cl_uint want_total = std::accumulate(in.begin(), in.end(), cl_uint{0});
    ocl::DeviceBuffer<cl_uint> d_in(ctx_, queue_, in), d_out(ctx_, n), total(ctx_, 1);
    scan.run(queue_, d_in.get(), d_out.get(), n, total.get());
    EXPECT_EQ(d_out.read(queue_), want) << "n=" << n;
    EXPECT_EQ(total.read(queue_)[0], want_total) << "n=" << n;
    // In place.
    scan.run(queue_, d_in.get(), d_in.get(), n, total.get());
    EXPECT_EQ(d_in.read(queue_), want) << "in place, n=" << n;
  }
}

}  // namespace
}  // namespace handsplat::test
