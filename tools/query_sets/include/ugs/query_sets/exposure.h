// Another exposure, white balance and tone curve than a photo was taken with:
// out = clamp(gain_c * in^gamma + offset_c) per channel on [0, 1] values. The
// robustness experiments' photos (ugs-make-queries --reexpose-to) and photo
// collections (ugs-reexpose-capture: a capture whose training photos look
// as if taken on different days, with different cameras' processing).
#pragma once

#include <array>
#include <cstdint>
#include <string>

#include "ugs/formats/image.h"

namespace ugs {

struct Exposure {
  std::array<double, 3> gain{1, 1, 1}, offset{0, 0, 0};
  double gamma = 1;
};

// "GR,GG,GB,OR,OG,OB,GAMMA": seven numbers, positive gains and gamma; throws
// std::invalid_argument naming the value otherwise.
Exposure ParseExposure(const std::string& text);
std::string FormatExposure(const Exposure& exposure);  // the same layout

// The image with the exposure applied (1 or 3 channels; a grey image takes
// the green channel's curve).
void ApplyExposure(const Exposure& exposure, Image* image);

// A random strong change, a pure function of (seed, index): overall gain
// log-uniform in [1/s, s] with s = 1 + 0.9 strength (a stop and more at
// strength 1), white balance per channel log-uniform within 1 +- 0.3
// strength (green fixed), gamma log-uniform in [1/g, g] with g = 1 +
// 0.4 strength, offsets uniform in +-0.04 strength. strength in [0, 1].
Exposure RandomExposure(uint64_t seed, uint64_t index, double strength);

}  // namespace ugs
