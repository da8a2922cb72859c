// Appearance adaptation between a render of the map and the query photo: a
// per-channel affine map photo ~ gain * render + offset, fitted robustly and
// applied to the render before matching and before the SSIM score, so that a
// photo taken at another exposure or white balance than the training photos
// compares with the map as if it had not been (docs/localization.md).
//
// The fit compares the two images' intensity distributions over the pixels
// the map covers, not pixel pairs: the render at a particle's start pose is
// off by a few pixels, and a per-pixel regression on misaligned pixels
// shrinks the gain towards zero (errors in the regressor), while matching
// quantiles does not care where in the region a value sits. Quantiles of the
// central range only, so clipped highlights and shadows do not pull the
// line; then a few reweighted refinements leave out the pixels that show
// something the map lacks (a person, a screen), which move quantiles.
#pragma once

#include <array>
#include <string>
#include <vector>

#include "ugs/formats/image.h"

namespace ugs {

struct AppearanceOptions {
  // Pixels the fit uses: render alpha at least this (the map covers them).
  double min_alpha = 0.9;
  // The quantile levels matched, evenly spaced in [low, high].
  double low_quantile = 0.05, high_quantile = 0.95;
  int num_quantiles = 19;
  // A fit needs this share of the image covered, else no change is made.
  double min_covered_fraction = 0.05;
  // Gains outside [1 / max_gain, max_gain] are clamped: beyond, the two
  // images do not show the same thing and the fit is not appearance.
  double max_gain = 4.0;
  // Reweighted refinements of the quantile fit that leave out the pixels
  // that show something else (ugs/localize/appearance.cc); 0: none.
  int refinement_iterations = 4;

  // Empty when valid; otherwise a sentence naming the field and value.
  std::string Validate() const;
};

struct AppearanceFit {
  bool valid = false;  // false: too few covered pixels (the render is left as it was)
  std::array<double, 3> gain{1, 1, 1};
  std::array<double, 3> offset{0, 0, 0};
  int num_pixels = 0;  // covered pixels the fit sampled (every other one of every other row)
};

// Fits photo ~ gain * render + offset per channel (a grey photo fits one
// line to the render's grey and applies it to all three channels). photo
// and render must have the same size; render_alpha holds width * height
// values. Throws std::invalid_argument on mismatched sizes or invalid options.
AppearanceFit FitAppearance(const Image& photo, const Image& render, const std::vector<float>& render_alpha,
                            const AppearanceOptions& options);

// The render with the fit applied, clamped to [0, 1]; unchanged if !fit.valid.
Image ApplyAppearance(const AppearanceFit& fit, const Image& render);

// Mean absolute difference of photo and RGB render over the pixels whose
// render alpha is at least min_alpha (a grey photo against the render's
// grey); infinity where there are none. Sizes as FitAppearance's.
double MeanAbsoluteDifference(const Image& photo, const Image& render, const std::vector<float>& render_alpha,
                              double min_alpha);

// Zero-mean normalised cross-correlation of the photo's and the render's
// grey (BT.601) over the pixels whose render alpha is at least min_alpha: 1
// where the render is the photo up to gain and offset. -2 where fewer than
// 64 pixels are covered or either image is uniform there. Sizes as
// MeanAbsoluteDifference's.
double CoveredZncc(const Image& photo, const Image& render, const std::vector<float>& render_alpha, double min_alpha);

}  // namespace ugs
