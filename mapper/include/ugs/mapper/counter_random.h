// Counter-based random numbers: every value is a pure function of (seed, key),
// so the built-in scene does not depend on loop order or thread scheduling and
// one seed always gives byte-identical output.
#pragma once

#include <cmath>
#include <cstdint>
#include <initializer_list>

namespace ugs {

// SplitMix64's finaliser: a bijective 64-bit mixer with good avalanche.
inline constexpr std::uint64_t MixBits(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ull;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
  return x ^ (x >> 31);
}

// A stream of independent draws addressed by integer keys, e.g.
// CounterRandom(seed).Key({surface, i, j}).Uniform(0) and .Uniform(1) are two
// independent numbers for grid cell (i, j) of that surface.
class CounterRandom {
 public:
  explicit constexpr CounterRandom(std::uint64_t state) : state_(MixBits(state)) {}

  // A sub-stream for the given keys (chained so that {a, b} != {b, a}).
  CounterRandom Key(std::initializer_list<std::int64_t> keys) const {
    std::uint64_t h = state_;
    for (std::int64_t k : keys) h = MixBits(h ^ static_cast<std::uint64_t>(k));
    return CounterRandom(h, 0);
  }

  std::uint64_t Bits(std::uint64_t draw) const { return MixBits(state_ + 0x632be59bd9b4e019ull * (draw + 1)); }

  // Uniform in [0, 1) with 53 random bits.
  double Uniform(std::uint64_t draw) const { return static_cast<double>(Bits(draw) >> 11) * 0x1.0p-53; }
  double Uniform(std::uint64_t draw, double lo, double hi) const { return lo + (hi - lo) * Uniform(draw); }

  // Standard normal by Box-Muller from draws 2 * draw and 2 * draw + 1.
  double Normal(std::uint64_t draw) const {
    const double u1 = 1.0 - Uniform(2 * draw);  // (0, 1]: log stays finite
    const double u2 = Uniform(2 * draw + 1);
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586 * u2);
  }

 private:
  constexpr CounterRandom(std::uint64_t raw_state, int) : state_(raw_state) {}
  std::uint64_t state_;
};

}  // namespace ugs
