// Seeded random vectors for the tests' inputs: one distribution per call, so a test names its seed and
// range in one line and the same seed gives the same data on every platform (std::mt19937 is specified;
// the distributions are libstdc++'s, the only library the project builds with).
#pragma once

#include <random>
#include <vector>

namespace handsplat::test {

// n values uniform in [lo, hi), drawn from rng (continues its sequence).
template <typename T = double>
std::vector<T> uniform_vector(std::mt19937& rng, size_t n, T lo = T(-1), T hi = T(1)) {
  std::uniform_real_distribution<T> u(lo, hi);
  std::vector<T> v(n);
  for (auto& x : v) x = u(rng);
  return v;
}

// n values uniform in [lo, hi) from a fresh generator seeded with seed.
template <typename T = double>
std::vector<T> uniform_vector(unsigned seed, size_t n, T lo = T(-1), T hi = T(1)) {
  std::mt19937 rng(seed);
  return uniform_vector<T>(rng, n, lo, hi);
}

// n values normal with mean 0 and the given standard deviation, drawn from rng.
template <typename T = double>
std::vector<T> normal_vector(std::mt19937& rng, size_t n, T stddev = T(1)) {
  std::normal_distribution<T> d(T(0), stddev);
  std::vector<T> v(n);
  for (auto& x : v) x = d(rng);
  return v;
}

template <typename T>
double dot(const std::vector<T>& a, const std::vector<T>& b) {
  double s = 0;
  for (size_t i = 0; i < a.size() && i < b.size(); ++i) s += static_cast<double>(a[i]) * b[i];
  return s;
}

}  // namespace handsplat::test
