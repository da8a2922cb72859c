// Colours that show a map's baked uncertainty in any splat viewer
// (`ugs-map export --color-by uncertainty`): each Gaussian's colour is its
// log10 uncertainty on a perceptual colour map (viridis: dark blue is well
// constrained, yellow poorly), its ends at percentiles of the constrained
// Gaussians so that a few extremes do not wash the rest out. Gaussians no
// training view constrained at all (information 0) are red, outside the map.
// The scale travels beside the PLY as JSON and as a colour-bar PNG.
#pragma once

#include <array>
#include <cstddef>
#include <string>
#include <vector>

namespace ugs {

struct UncertaintyColourOptions {
  // The colour map's ends: these percentiles of log10 uncertainty over the
  // constrained Gaussians (0 and 100: their minimum and maximum).
  double low_percentile = 2;
  double high_percentile = 98;

  // Empty when valid; otherwise a sentence naming the option and value.
  std::string Validate() const;
};

// What the colours mean.
struct UncertaintyColourScale {
  std::string colour_map = "viridis";
  double log10_min = 0, log10_max = 0;  // the colour map's ends (log10 uncertainty)
  std::array<float, 3> unconstrained_rgb = {1.f, 0.f, 0.f};
  std::size_t num_gaussians = 0;
  std::size_t num_unconstrained = 0;       // information 0: red
  std::size_t num_below = 0, num_above = 0;  // clamped to the ends
  // The colour map sampled at 11 evenly spaced values, min to max (rgb in
  // [0, 1]): what the JSON carries so a reader needs no table of its own.
  std::vector<std::array<float, 3>> stops;
};

// rgb (3 per Gaussian, in [0, 1]) from per-Gaussian uncertainty; information
// may be empty (then every Gaussian counts as constrained). Throws
// std::invalid_argument for options, sizes that differ, or no Gaussians.
UncertaintyColourScale ColourByUncertainty(const std::vector<float>& uncertainty,
                                           const std::vector<float>& information,
                                           const UncertaintyColourOptions& options, std::vector<float>* rgb);

// The viridis colour of t in [0, 1] (clamped), rgb in [0, 1].
std::array<float, 3> Viridis(double t);

// Beside the PLY: PATH.scale.json (the scale: colour map, ends, stops,
// counts) and PATH.scale.png (a labelled colour bar). Throws FormatError
// naming the file that cannot be written.
void WriteUncertaintyColourScale(const std::string& ply_path, const UncertaintyColourScale& scale);
std::string UncertaintyScaleJsonPath(const std::string& ply_path);
std::string UncertaintyScalePngPath(const std::string& ply_path);

}  // namespace ugs
