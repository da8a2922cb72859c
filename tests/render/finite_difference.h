// Central finite differences of the (float, piecewise smooth) forward
// renderer, for checking analytic gradients.
//
// The forward takes discrete decisions per pixel: the footprint square, the
// 1/255 skip, the 1e-4 stop, the near-plane cull. Where a step flips one, a
// central difference measures a jump, not a derivative. So each evaluation
// reports a per-pixel structure (the contributor count n_contrib) and
//   - a pixel whose structure differs at any stencil point from the base
//     render is unstable: the caller either drops it (and drops it from the
//     analytic side too) or, if it cannot, the step is halved;
//   - the Richardson extrapolations (4 D(h/2) - D(h)) / 3 at two step levels
//     (h and h/2) must agree, which catches what the structure misses: a
//     depth swap, a kink such as the 0.99 cap or the colour clamp inside the
//     stencil, float noise dominating; otherwise the step is halved.
// The derivative returned is the finer extrapolation, accurate to O(h^4).
#pragma once

#include <cmath>
#include <cstdint>
#include <functional>
#include <vector>

namespace ugs::testing {

// One forward evaluation: values_per_pixel values for every pixel, the
// pixels' structure, and the offset actually applied to the parameter (after
// rounding to float; power-of-two steps are exact for parameters of moderate
// magnitude).
struct FdSample {
  std::vector<double> values;
  std::vector<uint32_t> structure;
  double applied_offset = 0;
};

struct FdResult {
  bool valid = false;
  std::vector<double> checked;  // reduce(derivative, stable) at the trusted step
  std::vector<uint8_t> stable;  // per pixel
  double step = 0;              // the h that was trusted
};

struct FdOptions {
  double step = 1.0 / 1024;
  int max_halvings = 8;
  // Accepted ||R(h) - R(h/2)|| / ||R(h/2)||; differences below
  // absolute_floor always agree (derivatives that are zero up to float noise).
  double agreement = 2e-4;
  double absolute_floor = 0.0;
  bool allow_unstable_pixels = false;
};

inline double Norm(const std::vector<double>& v) {
  double sum = 0;
  for (double x : v) sum += x * x;
  return std::sqrt(sum);
}

// reduce maps the per-value derivatives (0 at unstable pixels) and the
// per-pixel stability to the quantities checked (e.g. the loss over the
// stable pixels, or every value).
inline FdResult CentralDifference(
    const std::function<FdSample(double)>& evaluate,
    const std::function<std::vector<double>(const std::vector<double>&, const std::vector<uint8_t>&)>& reduce,
    const FdOptions& options) {
  const FdSample base = evaluate(0.0);
  const std::size_t num_pixels = base.structure.size();
  const std::size_t per_pixel = num_pixels ? base.values.size() / num_pixels : 0;
  double step = options.step;
  for (int attempt = 0; attempt <= options.max_halvings; ++attempt, step *= 0.5) {
    FdSample samples[6];  // +-h, +-h/2, +-h/4
    std::vector<uint8_t> stable(num_pixels, 1);
    std::size_t num_unstable = 0;
    for (int k = 0; k < 6; ++k) {
      samples[k] = evaluate((k % 2 ? -1.0 : 1.0) * std::ldexp(step, -(k / 2)));
      for (std::size_t q = 0; q < num_pixels; ++q)
        if (stable[q] && samples[k].structure[q] != base.structure[q]) stable[q] = 0, ++num_unstable;
    }
    if (num_unstable > 0 && !options.allow_unstable_pixels) continue;
    const auto difference = [&](int level) {
      const FdSample& plus = samples[2 * level];
      const FdSample& minus = samples[2 * level + 1];
      std::vector<double> d(base.values.size(), 0.0);
      const double h = plus.applied_offset - minus.applied_offset;
      for (std::size_t j = 0; j < d.size(); ++j)
        if (stable[j / per_pixel]) d[j] = (plus.values[j] - minus.values[j]) / h;
      return reduce(d, stable);
    };
    const std::vector<double> d0 = difference(0), d1 = difference(1), d2 = difference(2);
    std::vector<double> coarse(d0.size()), fine(d0.size()), disagreement(d0.size());
    for (std::size_t j = 0; j < d0.size(); ++j) {
      coarse[j] = (4.0 * d1[j] - d0[j]) / 3.0;
      fine[j] = (4.0 * d2[j] - d1[j]) / 3.0;
      disagreement[j] = coarse[j] - fine[j];
    }
    const double gap = Norm(disagreement);
    if (gap > options.agreement * Norm(fine) && gap > options.absolute_floor) continue;
    return {true, fine, stable, step};
  }
  return {};
}

}  // namespace ugs::testing
