#include "ugs/query_sets/exposure.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>
#include <vector>

namespace ugs {
namespace {

// splitmix64: a counter-based stream, the same draws on any platform.
uint64_t Mix(uint64_t x) {
  x += 0x9e3779b97f4a7c15ull;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
  return x ^ (x >> 31);
}

// Uniform in [-1, 1), draw k of the key.
double Symmetric(uint64_t key, int k) { return double(Mix(key + uint64_t(k)) >> 11) * 0x1.0p-52 - 1.0; }

}  // namespace

Exposure ParseExposure(const std::string& text) {
  std::vector<double> v;
  std::stringstream s(text);
  std::string item;
  while (std::getline(s, item, ',')) {
    std::size_t used = 0;
    double x = 0;
    try {
      x = std::stod(item, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used == 0 || used != item.size() || !std::isfinite(x))
      throw std::invalid_argument("--exposure: \"" + item + "\" is not a number (in \"" + text + "\")");
    v.push_back(x);
  }
  if (v.size() != 7 || v[0] <= 0 || v[1] <= 0 || v[2] <= 0 || v[6] <= 0)
    throw std::invalid_argument("--exposure must be seven numbers GR,GG,GB,OR,OG,OB,GAMMA with positive gains and "
                                "gamma, got \"" + text + "\"");
  return {{v[0], v[1], v[2]}, {v[3], v[4], v[5]}, v[6]};
}

std::string FormatExposure(const Exposure& e) {
  std::ostringstream text;
  text.precision(4);
  text << e.gain[0] << ',' << e.gain[1] << ',' << e.gain[2] << ',' << e.offset[0] << ',' << e.offset[1] << ','
       << e.offset[2] << ',' << e.gamma;
  return text.str();
}

void ApplyExposure(const Exposure& exposure, Image* image) {
  for (std::size_t i = 0; i < image->data.size(); ++i) {
    const int c = image->channels == 3 ? int(i % 3) : 1;
    image->data[i] = float(std::clamp(
        exposure.gain[c] * std::pow(double(image->data[i]), exposure.gamma) + exposure.offset[c], 0.0, 1.0));
  }
}

Exposure RandomExposure(uint64_t seed, uint64_t index, double strength) {
  if (!(strength >= 0 && strength <= 1)) throw std::invalid_argument("RandomExposure: strength must be in [0, 1]");
  const uint64_t key = Mix(Mix(seed) ^ Mix(index + 0x51ed27));
  Exposure e;
  const double gain = std::pow(1 + 0.9 * strength, Symmetric(key, 0));
  const double balance = 0.3 * strength;
  e.gain = {gain * std::pow(1 + balance, Symmetric(key, 1)), gain, gain * std::pow(1 + balance, Symmetric(key, 2))};
  e.gamma = std::pow(1 + 0.4 * strength, Symmetric(key, 3));
  for (int c = 0; c < 3; ++c) e.offset[c] = 0.04 * strength * Symmetric(key, 4 + c);
  return e;
}

}  // namespace ugs
