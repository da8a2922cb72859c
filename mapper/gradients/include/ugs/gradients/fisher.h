// The diagonal of the Fisher information of rendered views with respect to
// every Gaussian's raw stored parameters (method-notes section 3, FisherRF):
//
//   H[k] = sum over views, pixels p and output channels c of (d out_{p,c} / d theta_k)^2,
//
// the diagonal of J^T J for a unit-variance Gaussian likelihood on the
// rendered outputs. Each pixel's derivative is squared before summing, and
// the derivative is the whole chain (blending, EWA projection, covariance,
// activations), never a squared partial passed on linearly. This is
// information, not variance: a poorly constrained parameter has a small H;
// its variance is ~1 / (H + lambda). docs/fisher.md has the math.
#pragma once

#include <cstddef>
#include <functional>
#include <string>
#include <vector>

#include "ugs/formats/camera_set.h"
#include "ugs/formats/gaussians.h"
#include "ugs/render/rasterizer.h"

namespace ugs {

enum class FisherOutput {
  kRgb,          // the three colour channels
  kDepth,        // the expected depth sum(w z) / sum(w)
  kRgbAndDepth,  // both: four channels per pixel
};

// The checks every Fisher accumulation makes of its renders: valid render
// options with a black background (the contract of the Fisher renders) and a
// FisherOutput value. Empty when valid; otherwise a sentence naming the field.
std::string ValidateFisherRenders(const RenderOptions& render, FisherOutput output);

struct FisherOptions {
  FisherOutput output = FisherOutput::kRgb;
  // Also every higher SH coefficient (f_rest_*), after the 14 base parameters.
  bool include_higher_sh = false;
  // The renders differentiated. background must be black (the Fisher
  // contract); num_threads is the accumulation's thread count (0: TBB's
  // default).
  RenderOptions render;

  // Empty when valid; otherwise a sentence naming the field and value.
  std::string Validate() const;
};

struct FisherDiagonal {
  std::size_t num_gaussians = 0;
  int params_per_gaussian = 0;
  std::vector<std::string> parameter_names;  // params_per_gaussian names
  std::vector<double> values;                // values[i * params_per_gaussian + k]
  int num_views = 0;

  double at(std::size_t gaussian, int parameter) const {
    return values[gaussian * params_per_gaussian + parameter];
  }
};

// mean_x mean_y mean_z log_scale_0..2 rot_w rot_x rot_y rot_z opacity_logit
// f_dc_0..2, then, with include_higher_sh, f_rest_0 .. f_rest_{3(K-1)-1} in
// the PLY's channel-major order (f_rest_{c (K-1) + k - 1} for coefficient k,
// channel c).
std::vector<std::string> FisherParameterNames(int sh_degree, bool include_higher_sh);

// Sums the information over the views, one at a time, each in parallel;
// progress(done, total) is called after each view. Deterministic: identical
// values for any thread count. Throws std::invalid_argument on invalid
// options, cloud or cameras (naming the view).
FisherDiagonal AccumulateFisher(const GaussianCloud& cloud, const std::vector<PosedImage>& views,
                                const FisherOptions& options,
                                const std::function<void(int done, int total)>& progress = {});

// CSV: header `index,<parameter names>`, then one row per Gaussian, values
// as %.9g. An external contract: with the default options each value is the
// sum over the views, pixels and the three colour channels of the squared
// derivative of the rendered channel value (black background) with respect
// to the raw PLY parameter. Throws std::runtime_error if the file cannot be
// written.
void WriteFisherCsv(const std::string& path, const FisherDiagonal& fisher);

}  // namespace ugs
