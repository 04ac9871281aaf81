// The per-frame parameters' host Adam (include/handsplat/train/frame_optimizer.hpp): the dense step
// equals the reference's (ref::adam_step) bit for bit; the lazy row step against the dense reference: identical when
// every row has a gradient every step; rows without one keep their values and state; a row's first step is lr per
// coordinate (Adam's bias-corrected m̂/√v̂ = sign g), however long it waited; bad shapes are refused. The shared
// correction moves every row by one Adam step on the summed gradient, whichever row had it, plus the gradient
// of terms on the offset itself; its prior's gradient against finite differences of a shift of every row.
#include <gtest/gtest.h>

#include <random>

#include "handsplat/ref/optim/adam.hpp"
#include "handsplat/train/frame_optimizer.hpp"
#include "support/finite_diff.hpp"
#include "support/random_data.hpp"

namespace handsplat::test {
namespace {

using train::lazy_row_adam_step;
using train::shared_offset_adam_step;
using train::shared_offset_prior;

constexpr int kWidth = 5, kRows = 4;

std::vector<double> random_vector(size_t n, std::mt19937& rng, double scale) {
  return normal_vector<double>(rng, n, scale);
}

train::HostAdamState zero_state(size_t n) { return {std::vector<double>(n, 0.0), std::vector<double>(n, 0.0), 0}; }
ref::AdamStateD zero_ref_state(size_t n) { return {std::vector<double>(n, 0.0), std::vector<double>(n, 0.0), 0}; }

// The trainer's host Adam is the reference's formula: bit for bit, state and all, over many steps.
TEST(DenseAdam, EqualsTheReferenceStepBitForBit) {
  std::mt19937 rng(11);
  const size_t n = 7;
  std::vector<double> got = random_vector(n, rng, 1.0), want = got;
  train::HostAdamState state;
  ref::AdamStateD ref_state;
  for (int it = 0; it < 30; ++it) {
    // Every third step has a zero gradient, where only the moments' decay moves the parameters.
    const auto g = it % 3 == 0 ? std::vector<double>(n, 0.0) : random_vector(n, rng, 0.5);
    train::dense_adam_step(got, g, state, 3e-3);
    ref::adam_step(want, g, ref_state, 3e-3);
  }
  EXPECT_EQ(got, want);
  EXPECT_EQ(state.m, ref_state.m);
  EXPECT_EQ(state.v, ref_state.v);
  EXPECT_EQ(state.step, ref_state.step);
  EXPECT_THROW(train::dense_adam_step(got, std::vector<double>(n + 1), state, 1e-3), std::invalid_argument);
}

TEST(LazyRowAdam, EqualsDenseAdamWhenEveryRowHasAGradient) {
  std::mt19937 rng(3);
  const size_t n = kWidth * kRows;
  std::vector<double> lazy = random_vector(n, rng, 1.0), dense = lazy;
  auto lazy_state = zero_state(n);
  auto dense_state = zero_ref_state(n);
  std::vector<int> steps;
  for (int it = 0; it < 20; ++it) {
    const auto g = random_vector(n, rng, 0.3);
    lazy_row_adam_step(lazy, g, kWidth, lazy_state, steps, 1e-2);
    ref::adam_step(dense, g, dense_state, 1e-2);
  }
  for (size_t i = 0; i < n; ++i) EXPECT_DOUBLE_EQ(lazy[i], dense[i]) << i;
  EXPECT_EQ(steps, std::vector<int>(kRows, 20));
}

TEST(LazyRowAdam, RowsWithoutAGradientStayAndAVisitMovesByTheRate) {
  std::mt19937 rng(5);
  const size_t n = kWidth * kRows;
  std::vector<double> v = random_vector(n, rng, 1.0);
  auto state = zero_state(n);
  std::vector<int> steps;
  const double lr = 1e-3;
  // Row 1 alone for 10 steps, then row 2 once.
  for (int it = 0; it < 10; ++it) {
    std::vector<double> g(n, 0.0);
    for (int c = 0; c < kWidth; ++c) g[kWidth + c] = 0.5 + c;
    lazy_row_adam_step(v, g, kWidth, state, steps, lr);
  }
  const std::vector<double> before = v;
  const train::HostAdamState state_before = state;
  std::vector<double> g(n, 0.0);
  for (int c = 0; c < kWidth; ++c) g[2 * kWidth + c] = c % 2 ? -1e-6 : 3e4;  // any magnitude
  lazy_row_adam_step(v, g, kWidth, state, steps, lr);
  for (int r : {0, 1, 3})
    for (int c = 0; c < kWidth; ++c) {
      const size_t i = static_cast<size_t>(r) * kWidth + c;
      EXPECT_EQ(v[i], before[i]) << "row " << r;
      EXPECT_EQ(state.m[i], state_before.m[i]) << "row " << r;
      EXPECT_EQ(state.v[i], state_before.v[i]) << "row " << r;
    }
  // First step of a row: lr · g / (|g| + ε) = lr · sign(g) within ε/|g| (1e-9 for the 1e-6 entries).
  for (int c = 0; c < kWidth; ++c) {
    const size_t i = 2 * kWidth + c;
    EXPECT_NEAR(before[i] - v[i], c % 2 ? -lr : lr, 2e-9 * lr) << c;
  }
  EXPECT_EQ(steps, (std::vector<int>{0, 10, 1, 0}));
}

TEST(LazyRowAdam, RefusesMismatchedShapes) {
  std::vector<double> v(10, 0.0), g(10, 1.0);
  auto state = zero_state(10);
  std::vector<int> steps;
  EXPECT_THROW(lazy_row_adam_step(v, g, 3, state, steps, 1e-3), std::invalid_argument);  // 10 % 3
  EXPECT_THROW(lazy_row_adam_step(v, g, 0, state, steps, 1e-3), std::invalid_argument);
  std::vector<double> short_g(9, 1.0);
  EXPECT_THROW(lazy_row_adam_step(v, short_g, 5, state, steps, 1e-3), std::invalid_argument);
  auto small = zero_state(5);
  EXPECT_THROW(lazy_row_adam_step(v, g, 5, small, steps, 1e-3), std::invalid_argument);
}

TEST(SharedOffsetAdam, EveryRowMovesByOneAdamStepOfTheSummedGradient) {
  std::mt19937 rng(7);
  const size_t n = kWidth * kRows;
  const std::vector<double> start = random_vector(n, rng, 1.0);
  std::vector<double> values = start;
  auto state = zero_state(kWidth);
  // The reference: the offset s as its own Adam parameter, stepped on Σ_rows dL/d(row).
  std::vector<double> offset(kWidth, 0.0);
  auto offset_state = zero_ref_state(kWidth);
  for (int it = 0; it < 12; ++it) {
    std::vector<double> g(n, 0.0);
    const int row = it % kRows;  // one sampled frame per iteration, as stage 1 does
    for (int c = 0; c < kWidth; ++c)
      g[static_cast<size_t>(row) * kWidth + c] = std::normal_distribution<double>(0.2, 1.0)(rng);
    if (it == 5)  // two rows at once (a multi-frame step) sum
      for (int c = 0; c < kWidth; ++c) g[static_cast<size_t>((row + 1) % kRows) * kWidth + c] = 0.5;
    std::vector<double> summed(kWidth, 0.0);
    for (size_t i = 0; i < n; ++i) summed[i % kWidth] += g[i];
    ref::adam_step(offset, summed, offset_state, 1e-2);
    shared_offset_adam_step(values, g, kWidth, state, 1e-2);
  }
  // values = start + s for every row, to rounding of the per-step additions (12 steps of ~1e-2).
  for (size_t i = 0; i < n; ++i) EXPECT_NEAR(values[i] - start[i], offset[i % kWidth], 1e-14) << i;
  EXPECT_EQ(state.step, 12);
}

TEST(SharedOffsetAdam, NoGradientMeansNoFirstStepAndBadShapesAreRefused) {
  std::vector<double> v(10, 1.0), g(10, 0.0);
  auto state = zero_state(5);
  shared_offset_adam_step(v, g, 5, state, 1e-3);  // m = 0: Adam's step is 0/(0 + ε) = 0
  EXPECT_EQ(v, std::vector<double>(10, 1.0));
  EXPECT_THROW(shared_offset_adam_step(v, g, 3, state, 1e-3), std::invalid_argument);  // 10 % 3
  auto wide = zero_state(10);
  EXPECT_THROW(shared_offset_adam_step(v, g, 5, wide, 1e-3), std::invalid_argument);  // state is [width]
  std::vector<double> short_g(9, 0.0);
  EXPECT_THROW(shared_offset_adam_step(v, short_g, 5, state, 1e-3), std::invalid_argument);
}

// The prior's gradient with respect to the offset s is the derivative of its value when every row of
// the track moves by s: central differences of that shift, at h = 1e-6 on values of order 1 (truncation
// ~h², rounding ~1e-16/h: 1e-9 absolute is far above both and far below the 1e-2 gradients).
TEST(SharedOffsetPrior, GradientIsTheDerivativeOfAShiftOfEveryRow) {
  std::mt19937 rng(11);
  const std::vector<double> initial = random_vector(kWidth * kRows, rng, 1.0);
  std::vector<double> values = initial;
  for (double& v : values) v += std::normal_distribution<double>(0.1, 0.3)(rng);
  const std::vector<int> columns = {0, 2, 3};
  const double w = 0.7;
  std::vector<double> got(kWidth, 0.0);
  const double value = shared_offset_prior(values, initial, kWidth, columns, w, got);
  auto shifted = [&](const std::vector<double>& s) {
    std::vector<double> v = values, unused(kWidth, 0.0);
    for (int r = 0; r < kRows; ++r)
      for (int c = 0; c < kWidth; ++c) v[r * kWidth + c] += s[static_cast<size_t>(c)];
    return shared_offset_prior(v, initial, kWidth, columns, w, unused);
  };
  EXPECT_DOUBLE_EQ(shifted(std::vector<double>(kWidth, 0.0)), value);
  expect_matches_finite_differences(shifted, std::vector<double>(kWidth, 0.0), got, {1e-6, 1e-9, 0.0}, "prior");
  EXPECT_EQ(got[1], 0.0);  // columns outside the set: no gradient
  EXPECT_EQ(got[4], 0.0);
  EXPECT_GT(std::abs(got[0]), 1e-3);
  // At the initial estimate the prior is zero, and so is its gradient.
  std::vector<double> zero(kWidth, 0.0);
  EXPECT_EQ(shared_offset_prior(initial, initial, kWidth, columns, w, zero), 0.0);
  EXPECT_EQ(zero, std::vector<double>(kWidth, 0.0));
}

// The offset gradient enters the step as one more summand: a step with rows' gradients g and offset
// gradient q equals a step whose first row carries g_0 + q.
TEST(SharedOffsetPrior, OffsetGradientAddsToTheSummedRows) {
  std::mt19937 rng(5);
  const std::vector<double> start = random_vector(kWidth * kRows, rng, 1.0);
  const std::vector<double> g = random_vector(kWidth * kRows, rng, 1.0), q = random_vector(kWidth, rng, 1.0);
  std::vector<double> a = start, b = start, folded = g;
  for (int c = 0; c < kWidth; ++c) folded[static_cast<size_t>(c)] += q[static_cast<size_t>(c)];
  auto sa = zero_state(kWidth), sb = zero_state(kWidth);
  shared_offset_adam_step(a, g, kWidth, sa, 1e-2, &q);
  shared_offset_adam_step(b, folded, kWidth, sb, 1e-2);
  for (size_t i = 0; i < a.size(); ++i) EXPECT_NEAR(a[i], b[i], 1e-15) << i;
}

TEST(SharedOffsetPrior, BadShapesAndColumnsAreRefused) {
  const std::vector<double> v(10, 1.0);
  std::vector<double> g(5, 0.0), wrong(4, 0.0);
  EXPECT_THROW(shared_offset_prior(v, std::vector<double>(9, 1.0), 5, {0}, 1.0, g), std::invalid_argument);
  EXPECT_THROW(shared_offset_prior(v, v, 5, {5}, 1.0, g), std::invalid_argument);  // column past the width
  EXPECT_THROW(shared_offset_prior(v, v, 5, {-1}, 1.0, g), std::invalid_argument);
  EXPECT_THROW(shared_offset_prior(v, v, 5, {0}, 1.0, wrong), std::invalid_argument);
  EXPECT_THROW(shared_offset_prior({}, {}, 5, {0}, 1.0, g), std::invalid_argument);  // no rows
  auto state = zero_state(5);
  std::vector<double> vv = v;
  EXPECT_THROW(shared_offset_adam_step(vv, std::vector<double>(10, 0.0), 5, state, 1e-3, &wrong),
               std::invalid_argument);
}

}  // namespace
}  // namespace handsplat::test
