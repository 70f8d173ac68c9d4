// Seeded random numbers for the synthetic corpus with every distribution written out here:
// std::mt19937_64's sequence is fixed by the standard, the std distributions are not, so the
// same seed gives the same corpus with any standard library.
#pragma once

#include <cmath>
#include <cstdint>
#include <initializer_list>
#include <random>

namespace llanim::data::synth {

// SplitMix64 finaliser: decorrelates nearby seeds (clip 3 vs clip 4).
inline uint64_t mix64(uint64_t x) {
  x += 0x9e3779b97f4a7c15ull;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
  return x ^ (x >> 31);
}

// One seed per (corpus seed, purpose, indices...), so that each clip and role draws from its
// own stream and clips can be generated in any order or in parallel.
inline uint64_t derive_seed(uint64_t seed, std::initializer_list<uint64_t> keys) {
  uint64_t h = mix64(seed);
  for (uint64_t k : keys) h = mix64(h ^ mix64(k + 0x632be59bd9b4e019ull));
  return h;
}

class Rng {
 public:
  explicit Rng(uint64_t seed) : gen_(seed) {}
  uint64_t next() { return gen_(); }
  // [0, 1) with 53 random bits.
  double uniform() { return static_cast<double>(gen_() >> 11) * 0x1.0p-53; }
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  bool chance(double p) { return uniform() < p; }
  // 0 .. n-1 (n > 0); the modulo bias is below 2^-40 for the small n used here.
  int below(int n) { return static_cast<int>(gen_() % static_cast<uint64_t>(n)); }
  // Standard normal by Box-Muller (one value per call, the sine branch is dropped).
  double normal() {
    const double u1 = 1.0 - uniform();  // (0, 1]
    const double u2 = uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586 * u2);
  }

 private:
  std::mt19937_64 gen_;
};

}  // namespace llanim::data::synth
