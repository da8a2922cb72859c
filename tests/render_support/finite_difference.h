// Central finite differences of the (float, piecewise smooth) forward
// renderer, for checking analytic gradients.
//
// The forward takes discrete decisions: per pixel the footprint square, the
// 1/255 skip, the 1e-4 stop, the near-plane cull (jumps), the 0.99 cap
// (a kink), per Gaussian the colour's clamp at 0 and the tx/tz clamp (kinks).
// Each evaluation reports a per-pixel structure recording them
// (DecisionStructure); a pixel whose structure differs at any stencil point
// from the base render is unstable there: the caller either drops it (and
// drops it from the analytic side too), or has it differenced at the largest
// smaller step where it is stable. On the pixels used the rendered values
// are smooth functions of the step.
//
// Float rounding makes small steps noisy, nonlinearity makes large ones
// inaccurate. Steps h = step, step/2, ... are tried; each gives two
// Richardson extrapolations (4 D(h/2) - D(h)) / 3 and (4 D(h/4) - D(h/2)) / 3
// per value; the caller's reduction of each (e.g. a sum, or a sum of
// squares) is compared, their gap estimating the error; the first step whose
// relative gap is below `agreement` is kept (the largest: the least noisy).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <functional>
#include <vector>

#include "ugs/formats/camera.h"
#include "ugs/formats/gaussians.h"
#include "ugs/formats/pose.h"
#include "ugs/render/projection.h"
#include "ugs/render/rasterizer.h"
#include "ugs/render/spherical_harmonics.h"
#include "ugs/render/splat_math.h"

namespace ugs::testing {

// Per pixel, the forward's discrete decisions that matter for smoothness:
// the contributor count (it changes when a Gaussian enters or leaves the
// pixel's blend, or the stop moves), and, for the Gaussians listed (all when
// `gaussians` is empty), whether their alpha is capped at the pixel and
// whether their colour channels or their tx/tz, ty/tz are clamped. Values
// are only compared for equality.
inline std::vector<uint32_t> DecisionStructure(const RenderResult& render, const GaussianCloud& cloud,
                                               const PinholeCamera& camera, const Rigid3d& cam_from_world,
                                               const RenderOptions& options,
                                               const std::vector<std::size_t>& gaussians = {}) {
  std::vector<uint32_t> structure(render.n_contrib.begin(), render.n_contrib.end());
  const ProjectionCamera pc = MakeProjectionCamera(camera, cam_from_world, options.near_plane);
  const int degree = options.sh_degree < 0 ? cloud.sh_degree : std::min(options.sh_degree, cloud.sh_degree);
  const auto visit = [&](std::size_t i) {
    ProjectedGaussian p;
    if (!ProjectGaussian(cloud, i, pc, options, &p)) return;
    const float* m = &cloud.means[3 * i];
    float p_cam[3], dir[3];
    for (int k = 0; k < 3; ++k) {
      p_cam[k] = pc.rotation[k * 3] * m[0] + pc.rotation[k * 3 + 1] * m[1] + pc.rotation[k * 3 + 2] * m[2] +
                 pc.translation[k];
      dir[k] = m[k] - pc.centre[k];
    }
    const float norm = std::sqrt(dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2]);
    for (float& d : dir) d /= norm;
    float rgb[3];
    EvaluateShColour(&cloud.sh[i * cloud.num_sh_coefficients() * 3], degree, dir, rgb);
    const float rx = p_cam[0] / p_cam[2], ry = p_cam[1] / p_cam[2];
    const uint32_t flags = (rgb[0] == 0.f) | (rgb[1] == 0.f) << 1 | (rgb[2] == 0.f) << 2 |
                           (rx < -pc.lim_x_neg) << 3 | (rx > pc.lim_x_pos) << 4 | (ry < -pc.lim_y_neg) << 5 |
                           (ry > pc.lim_y_pos) << 6;
    const uint32_t salt = 2654435761u * static_cast<uint32_t>(i + 1);
    for (int y = p.y_min; y <= p.y_max; ++y) {
      for (int x = p.x_min; x <= p.x_max; ++x) {
        const float power = GaussianPower(p.conic_a, p.conic_b, p.conic_c, p.mean_x - x, p.mean_y - y);
        if (GaussianAlpha(p.opacity, power) < kMinAlpha) continue;  // the footprint's idle fringe
        const bool capped = p.opacity * ExpNonPositive(power) > kMaxAlpha;
        structure[static_cast<std::size_t>(y) * camera.width + x] += salt * (1 + flags + (capped ? 128 : 0));
      }
    }
  };
  if (gaussians.empty())
    for (std::size_t i = 0; i < cloud.size(); ++i) visit(i);
  for (std::size_t i : gaussians) visit(i);
  return structure;
}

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
  // No value and no decision changed at the largest step: the parameter has
  // no effect resolvable in float (derivative then empty; not valid).
  bool unchanged = false;
  std::vector<double> checked;     // reduce(derivative, stable)
  std::vector<double> derivative;  // per value, 0 at dropped pixels
  std::vector<uint8_t> stable;     // per pixel: 0 where dropped
  double step = 0;                 // the largest h used
  // Estimated float noise of `derivative`, per value: 16 float roundings of
  // the value, over the difference's step. When not valid: that of the
  // largest step tried.
  std::vector<double> noise;
};

enum class UnstablePixels {
  kDrop,    // leave them out (the caller leaves them out of the analytic side too)
  kRefine,  // difference each at the largest step where it is stable
};

struct FdOptions {
  double step = 1.0 / 1024;
  int max_halvings = 8;
  // Largest accepted ||R(h) - R(h/2)|| / ||R(h/2)|| of the reduced values.
  double agreement = 2e-4;
  UnstablePixels unstable_pixels = UnstablePixels::kDrop;
};

inline double Norm(const std::vector<double>& v) {
  double sum = 0;
  for (double x : v) sum += x * x;
  return std::sqrt(sum);
}

// A reduce for samples of four values per pixel (r, g, b, depth): the sums of
// the squared derivatives of the colour and of the depth, the quantities a
// Fisher diagonal with colour and depth outputs is checked on.
inline std::vector<double> SquareSumsOfColourAndDepth(const std::vector<double>& d, const std::vector<uint8_t>&) {
  std::vector<double> sums(2, 0.0);
  for (std::size_t j = 0; j < d.size(); ++j) sums[j % 4 == 3] += d[j] * d[j];
  return sums;
}

// reduce maps the per-value derivatives (0 at dropped pixels) and the
// per-pixel stability to the quantities checked (e.g. the loss over the
// stable pixels, or the sums of squares).
inline FdResult CentralDifference(
    const std::function<FdSample(double)>& evaluate,
    const std::function<std::vector<double>(const std::vector<double>&, const std::vector<uint8_t>&)>& reduce,
    const FdOptions& options) {
  const FdSample base = evaluate(0.0);
  const std::size_t num_pixels = base.structure.size();
  const std::size_t per_pixel = num_pixels ? base.values.size() / num_pixels : 0;
  // Evaluations at +-step 2^-k, computed once each.
  std::vector<FdSample> plus, minus;
  const auto level = [&](int k) {
    while (static_cast<int>(plus.size()) <= k) {
      const double h = std::ldexp(options.step, -static_cast<int>(plus.size()));
      plus.push_back(evaluate(h));
      minus.push_back(evaluate(-h));
    }
  };
  // Pixel q keeps its structure at levels k, k+1, k+2.
  const auto stable_from = [&](std::size_t q, int k) {
    level(k + 2);
    for (int l = k; l <= k + 2; ++l)
      if (plus[l].structure[q] != base.structure[q] || minus[l].structure[q] != base.structure[q]) return false;
    return true;
  };
  const int last = options.max_halvings;
  FdResult first_invalid;  // not valid; its noise is that of the largest step tried
  for (int attempt = 0; attempt <= last; ++attempt) {
    // Each pixel's first level; past `last`: dropped.
    std::vector<int> first(num_pixels, attempt);
    std::vector<uint8_t> stable(num_pixels, 1);
    bool any_unstable = false;
    for (std::size_t q = 0; q < num_pixels; ++q) {
      if (options.unstable_pixels == UnstablePixels::kRefine)
        while (first[q] <= last && !stable_from(q, first[q])) ++first[q];
      else if (!stable_from(q, attempt))
        first[q] = last + 1;
      if (first[q] > last) stable[q] = 0, any_unstable = true;
    }
    if (any_unstable && options.unstable_pixels == UnstablePixels::kRefine) break;  // smaller steps cannot help
    // The per-value differences at each pixel's level + offset, and their extrapolation.
    const auto difference = [&](std::size_t j, int offset) {
      const int k = first[j / per_pixel] + offset;
      return (plus[k].values[j] - minus[k].values[j]) / (plus[k].applied_offset - minus[k].applied_offset);
    };
    std::vector<double> coarse(base.values.size(), 0.0), fine(base.values.size(), 0.0), noise(base.values.size(), 0.0);
    bool resolved = false;
    for (std::size_t j = 0; j < base.values.size(); ++j) {
      if (!stable[j / per_pixel]) continue;
      const double d0 = difference(j, 0), d1 = difference(j, 1), d2 = difference(j, 2);
      resolved = resolved || d0 != 0.0 || d1 != 0.0 || d2 != 0.0;
      coarse[j] = (4.0 * d1 - d0) / 3.0;
      fine[j] = (4.0 * d2 - d1) / 3.0;
      const int k = first[j / per_pixel] + 2;
      if (fine[j] != 0.0)
        noise[j] = 16.0 * std::ldexp(std::abs(base.values[j]), -23) /
                   (plus[k].applied_offset - minus[k].applied_offset);
    }
    const std::vector<double> r0 = reduce(coarse, stable), r1 = reduce(fine, stable);
    std::vector<double> disagreement(r0.size());
    for (std::size_t j = 0; j < r0.size(); ++j) disagreement[j] = r0[j] - r1[j];
    FdResult result{resolved && Norm(disagreement) <= options.agreement * Norm(r1), false, r1, fine, stable,
                    std::ldexp(options.step, -attempt), noise};
    if (result.valid) return result;
    if (first_invalid.noise.empty() && resolved) first_invalid = result;
    // No value changed at all, and no decision: smaller steps cannot resolve more.
    if (!resolved && !any_unstable) {
      if (attempt == 0) first_invalid.unchanged = true;
      break;
    }
  }
  return first_invalid;
}

}  // namespace ugs::testing
