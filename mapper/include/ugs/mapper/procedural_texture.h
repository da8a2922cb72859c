// Procedural texture building blocks for the built-in scene: lattice value
// noise, fractal sums of it and a few man-made patterns. Everything is a pure
// function of (random stream, surface coordinates in metres), so a colour does
// not depend on the order in which surfaces are sampled.
#pragma once

#include <Eigen/Core>

#include "ugs/mapper/counter_random.h"

namespace ugs {

// Smoothly interpolated (quintic) lattice noise in [0, 1] with unit cell size.
double ValueNoise(const CounterRandom& random, double x, double y);

// Fractal sum of `octaves` value-noise layers; the first has cells of
// `cell_size` metres, each next one half the size and half the amplitude.
// Result in [0, 1].
double FractalNoise(const CounterRandom& random, double x, double y, double cell_size, int octaves);

// 1 on even squares, 0 on odd ones, squares of `size` metres.
int Checker(double x, double y, double size);

// Running-bond brick wall: returns true on mortar; *brick_id (when given)
// identifies the brick so each can get its own shade.
bool Brick(double x, double y, double brick_width, double brick_height, double mortar, std::int64_t* brick_id);

// Text-like marks: rows of dark dashes of random lengths on a light
// background, like printed lines seen from afar. Returns ink coverage 0..1.
double TextLines(const CounterRandom& random, double x, double y, double line_pitch, double glyph_width);

// Linear blend a + t (b - a).
inline Eigen::Vector3d Mix(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double t) { return a + t * (b - a); }

// Hue (0..1, wrapping), saturation and value to RGB in [0, 1].
Eigen::Vector3d HsvToRgb(double hue, double saturation, double value);

}  // namespace ugs
