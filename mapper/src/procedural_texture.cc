#include "ugs/mapper/procedural_texture.h"

#include <algorithm>
#include <cmath>

namespace ugs {
namespace {

double Quintic(double t) { return t * t * t * (t * (t * 6.0 - 15.0) + 10.0); }

double LatticeValue(const CounterRandom& random, std::int64_t i, std::int64_t j) {
  return random.Key({i, j}).Uniform(0);
}

}  // namespace

double ValueNoise(const CounterRandom& random, double x, double y) {
  const double fx = std::floor(x), fy = std::floor(y);
  const auto i = static_cast<std::int64_t>(fx), j = static_cast<std::int64_t>(fy);
  const double tx = Quintic(x - fx), ty = Quintic(y - fy);
  const double v00 = LatticeValue(random, i, j), v10 = LatticeValue(random, i + 1, j);
  const double v01 = LatticeValue(random, i, j + 1), v11 = LatticeValue(random, i + 1, j + 1);
  const double bottom = v00 + tx * (v10 - v00);
  const double top = v01 + tx * (v11 - v01);
  return bottom + ty * (top - bottom);
}

double FractalNoise(const CounterRandom& random, double x, double y, double cell_size, int octaves) {
  double sum = 0, amplitude = 1, total = 0, frequency = 1.0 / cell_size;
  for (int octave = 0; octave < octaves; ++octave) {
    // Each octave has its own lattice so that octaves do not align.
    sum += amplitude * ValueNoise(random.Key({octave}), x * frequency, y * frequency);
    total += amplitude;
    amplitude *= 0.5;
    frequency *= 2.0;
  }
  return sum / total;
}

int Checker(double x, double y, double size) {
  const auto i = static_cast<std::int64_t>(std::floor(x / size));
  const auto j = static_cast<std::int64_t>(std::floor(y / size));
  return ((i + j) % 2 + 2) % 2 == 0 ? 1 : 0;
}

bool Brick(double x, double y, double brick_width, double brick_height, double mortar, std::int64_t* brick_id) {
  const auto row = static_cast<std::int64_t>(std::floor(y / brick_height));
  // Every other row is shifted by half a brick: the running bond.
  const double shifted_x = x + ((row % 2 + 2) % 2) * 0.5 * brick_width;
  const auto column = static_cast<std::int64_t>(std::floor(shifted_x / brick_width));
  if (brick_id) *brick_id = row * 1000003 + column;
  const double in_x = shifted_x - column * brick_width;
  const double in_y = y - row * brick_height;
  return in_x < mortar || in_y < mortar;
}

double TextLines(const CounterRandom& random, double x, double y, double line_pitch, double glyph_width) {
  const auto line = static_cast<std::int64_t>(std::floor(y / line_pitch));
  const double in_line = y / line_pitch - line;
  // Glyph band takes the middle 55% of the line pitch; the rest is leading.
  if (in_line < 0.2 || in_line > 0.75) return 0.0;
  const CounterRandom line_random = random.Key({line});
  // Each line ends at its own random length, like ragged-right text.
  const double line_end = line_random.Uniform(0, 0.55, 1.0);
  const double line_start = line_random.Uniform(1, 0.0, 0.08);
  const double along = x / (40.0 * glyph_width);  // a line holds ~40 glyphs
  const double in_text = along - std::floor(along);
  if (in_text < line_start || in_text > line_end) return 0.0;
  const auto glyph = static_cast<std::int64_t>(std::floor(x / glyph_width));
  const CounterRandom glyph_random = line_random.Key({glyph});
  // About one glyph in six is a space between words.
  if (glyph_random.Uniform(0) < 0.17) return 0.0;
  return glyph_random.Uniform(1, 0.45, 1.0);
}

Eigen::Vector3d HsvToRgb(double hue, double saturation, double value) {
  const double h = (hue - std::floor(hue)) * 6.0;
  const int sector = std::min(5, static_cast<int>(h));
  const double f = h - sector;
  const double p = value * (1 - saturation), q = value * (1 - saturation * f), t = value * (1 - saturation * (1 - f));
  switch (sector) {
    case 0: return {value, t, p};
    case 1: return {q, value, p};
    case 2: return {p, value, t};
    case 3: return {p, q, value};
    case 4: return {t, p, value};
    default: return {value, p, q};
  }
}

}  // namespace ugs
