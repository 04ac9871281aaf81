// RadixSort: keys and values exactly equal to std::stable_sort on the low key bits, for every pass
// count, ragged sizes, heavy duplicates (stability) and extreme keys.
#include <gtest/gtest.h>

#include <algorithm>
#include <numeric>
#include <random>

#include "handsplat/ops/sort/radix_sort.hpp"
#include "support/cl_fixture.hpp"

namespace handsplat::test {
namespace {

class RadixSortTest : public ClTest {};

void check_sort(ocl::Context& ctx, ocl::Queue& q, ops::RadixSort& sorter, std::vector<cl_uint> keys, int bits) {
  const size_t n = keys.size();
  std::vector<cl_uint> vals(n);
  std::iota(vals.begin(), vals.end(), 0u);
  std::vector<size_t> idx(n);
  std::iota(idx.begin(), idx.end(), size_t{0});
  std::stable_sort(idx.begin(), idx.end(), [&](size_t a, size_t b) { return keys[a] < keys[b]; });
  std::vector<cl_uint> want_k(n), want_v(n);
  for (size_t i = 0; i < n; ++i) {
    want_k[i] = keys[idx[i]];
    want_v[i] = vals[idx[i]];
  }
  ocl::DeviceBuffer<cl_uint> dk(ctx, q, keys), dv(ctx, n), sk(ctx, n), sv(ctx, n);
  sorter.iota(q, dv, n);
  sorter.sort(q, dk, dv, sk, sv, n, bits);
  ASSERT_EQ(dk.read(q), want_k) << "n=" << n << " bits=" << bits;
  ASSERT_EQ(dv.read(q), want_v) << "n=" << n << " bits=" << bits;
}

TEST_F(RadixSortTest, MatchesStableSortAcrossBitWidthsAndSizes) {
  ops::RadixSort sorter(ctx_);
  std::mt19937 rng(11);
  for (int bits : {1, 4, 10, 11, 12, 22, 23, 32}) {
    for (size_t n : {size_t{0}, size_t{1}, size_t{2}, size_t{127}, size_t{129}, size_t{5000}}) {
      std::vector<cl_uint> keys(n);
      const uint64_t range = bits == 32 ? 0xffffffffull : (1ull << bits) - 1;
      std::uniform_int_distribution<uint64_t> u(0, range);
      for (auto& k : keys) k = static_cast<cl_uint>(u(rng));
      check_sort(ctx_, queue_, sorter, keys, bits);
    }
  }
}

TEST_F(RadixSortTest, IsStableUnderHeavyDuplicates) {
  ops::RadixSort sorter(ctx_);
  std::mt19937 rng(5);
  std::uniform_int_distribution<cl_uint> u(0, 3);
  std::vector<cl_uint> keys(70001);
  for (auto& k : keys) k = u(rng);
  check_sort(ctx_, queue_, sorter, keys, 2);
}

TEST_F(RadixSortTest, ExtremeKeys) {
  ops::RadixSort sorter(ctx_);
  check_sort(ctx_, queue_, sorter, {0xffffffffu, 0u, 0x80000000u, 0x7fffffffu, 0xffffffffu, 1u, 0u}, 32);
}

TEST_F(RadixSortTest, PassCount) {
  EXPECT_EQ(ops::RadixSort::passes_for(0), 0);
  EXPECT_EQ(ops::RadixSort::passes_for(10), 1);
  EXPECT_EQ(ops::RadixSort::passes_for(12), 2);
  EXPECT_EQ(ops::RadixSort::passes_for(32), 3);
}

TEST_F(RadixSortTest, RejectsShortBuffers) {
  ops::RadixSort sorter(ctx_);
  ocl::DeviceBuffer<cl_uint> a(ctx_, 4), b(ctx_, 4), c(ctx_, 4), d(ctx_, 3);
  EXPECT_THROW(sorter.sort(queue_, a, b, c, d, 4, 8), std::length_error);
}

}  // namespace
}  // namespace handsplat::test
