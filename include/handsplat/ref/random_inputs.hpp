// Seeded random inputs for comparing kernels with their references: the kernel tests, the benches
// and `handsplat selftest` draw the same images and masks from the same seeds.
#pragma once

#include <random>
#include <vector>

namespace handsplat::ref {

// n values uniform in [0, 1).
inline std::vector<float> uniform(size_t n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(0.f, 1.f);
  std::vector<float> v(n);
  for (auto& x : v) x = u(rng);
  return v;
}

// n values, each 1 with probability p and 0 otherwise.
inline std::vector<float> random_mask(size_t n, unsigned seed, double p) {
  std::mt19937 rng(seed);
  std::bernoulli_distribution b(p);
  std::vector<float> m(n);
  for (auto& v : m) v = b(rng) ? 1.f : 0.f;
  return m;
}

}  // namespace handsplat::ref
