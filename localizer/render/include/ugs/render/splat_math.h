// The per-pixel arithmetic of Gaussian blending, written once as templates
// over the number type: the scalar instantiation serves the tests' reference
// renderer, the 16-lane GCC/Clang vector instantiation the fast rasterizer.
// Both execute the same IEEE operations in the same order (the render library
// and the tests are built with -ffp-contract=off), so they take the same
// discrete decisions (the 1/255 skip, the 1e-4 stop) on the same floats.
#pragma once

#include <bit>
#include <cmath>
#include <cstdint>

namespace ugs {

// INRIA 3DGS blending thresholds.
inline constexpr float kMinAlpha = 1.0f / 255.0f;
inline constexpr float kMaxAlpha = 0.99f;
inline constexpr float kMinTransmittance = 1e-4f;

// Float lanes for the blending loop: 16 lanes are one row of a 16x16 tile;
// narrow Gaussians use 8 or 4 (GCC/Clang vector extensions: AVX-512, AVX2
// or SSE, whatever the target has).
using Float4 = float __attribute__((vector_size(16)));
using Float8 = float __attribute__((vector_size(32)));
using Float16 = float __attribute__((vector_size(64)));
using Int4 = int32_t __attribute__((vector_size(16)));
using Int8 = int32_t __attribute__((vector_size(32)));
using Int16 = int32_t __attribute__((vector_size(64)));

namespace simd {

template <typename F> struct IntLanes;
template <> struct IntLanes<Float4> { using type = Int4; };
template <> struct IntLanes<Float8> { using type = Int8; };
template <> struct IntLanes<Float16> { using type = Int16; };
template <typename F> using IntOf = typename IntLanes<F>::type;

inline float Floor(float x) { return std::floor(x); }
template <typename F>
inline F Floor(F x) {
  // Truncation then a correction; exact (as std::floor) for |x| < 2^31.
  const F truncated = __builtin_convertvector(__builtin_convertvector(x, IntOf<F>), F);
  return truncated > x ? truncated - 1.0f : truncated;
}
inline float Pow2(float n) { return std::bit_cast<float>((static_cast<int32_t>(n) + 127) << 23); }
template <typename F>
inline F Pow2(F n) { return (F)((__builtin_convertvector(n, IntOf<F>) + 127) << 23); }
inline float Select(bool mask, float a, float b) { return mask ? a : b; }
template <typename Mask, typename F>
inline F Select(Mask mask, F a, F b) { return mask ? a : b; }

}  // namespace simd

// exp(x) for x <= 0, relative error < 3e-7 (Cephes' expf polynomial).
// Written here because std::exp does not vectorise without -ffast-math, and
// the fast and reference paths must agree bit for bit. Inputs below -87
// return 0 (alpha would be far below 1/255 there).
template <typename F>
inline F ExpNonPositive(F x) {
  const F limit = F{} - 87.0f;
  const F clamped = simd::Select(x < limit, limit, x);
  const F n = simd::Floor(clamped * 1.44269504088896341f + 0.5f);
  const F r = (clamped - n * 0.693359375f) - n * -2.12194440e-4f;
  F p = F{} + 1.9875691500e-4f;
  p = p * r + 1.3981999507e-3f;
  p = p * r + 8.3334519073e-3f;
  p = p * r + 4.1665795894e-2f;
  p = p * r + 1.6666665459e-1f;
  p = p * r + 5.0000001201e-1f;
  p = p * (r * r) + r + 1.0f;
  return simd::Select(x < limit, F{}, p * simd::Pow2(n));
}

// Exponent of the 2D Gaussian at offset (dx, dy) = mean - pixel, with the
// conic (inverse 2D covariance) (a, b, c): -0.5 (a dx^2 + c dy^2) - b dx dy.
template <typename F, typename G>
inline F GaussianPower(float conic_a, float conic_b, float conic_c, F dx, G dy) {
  return -0.5f * (conic_a * dx * dx + conic_c * dy * dy) - conic_b * dx * dy;
}

// Alpha of one Gaussian at one pixel, before the 1/255 skip:
// min(0.99, opacity * exp(power)); 0 where power > 0.
template <typename F>
inline F GaussianAlpha(float opacity, F power) {
  const F alpha = opacity * ExpNonPositive(power);
  const F capped = simd::Select(alpha > kMaxAlpha, F{} + kMaxAlpha, alpha);
  return simd::Select(power > 0.0f, F{}, capped);
}

}  // namespace ugs
