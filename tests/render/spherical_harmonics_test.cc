// The renderer's hand-expanded 3DGS SH polynomials against real spherical
// harmonics written from the textbook definition (render_support/real_sh.h:
// associated Legendre recurrence, K_l^m normalisation, Condon-Shortley phase).
#include "ugs/render/spherical_harmonics.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>

#include "render_support/real_sh.h"

namespace ugs {
namespace {

void RandomDirection(std::mt19937_64& rng, double dir[3]) {
  std::normal_distribution<double> normal(0.0, 1.0);
  double norm = 0.0;
  for (int k = 0; k < 3; ++k) norm += (dir[k] = normal(rng)) * dir[k];
  for (int k = 0; k < 3; ++k) dir[k] /= std::sqrt(norm);
}

// The textbook functions themselves: the 3DGS constants C0, C1 (with its -y,
// z, -x band order), and the first C2 / C3 constants come out of the formula.
TEST(SphericalHarmonics, TextbookFormulaGivesThe3dgsConstants) {
  const double x = 0.48, y = -0.6, z = 0.64;  // unit
  const double dir[3] = {x, y, z};
  EXPECT_NEAR(testing::RealSphericalHarmonic(0, 0, dir), 0.28209479177387814, 1e-15);
  EXPECT_NEAR(testing::RealSphericalHarmonic(1, -1, dir), -0.4886025119029199 * y, 1e-15);
  EXPECT_NEAR(testing::RealSphericalHarmonic(1, 0, dir), 0.4886025119029199 * z, 1e-15);
  EXPECT_NEAR(testing::RealSphericalHarmonic(1, 1, dir), -0.4886025119029199 * x, 1e-15);
  EXPECT_NEAR(testing::RealSphericalHarmonic(2, -2, dir), 1.0925484305920792 * x * y, 1e-14);
  EXPECT_NEAR(testing::RealSphericalHarmonic(3, -3, dir), -0.5900435899266435 * y * (3 * x * x - y * y), 1e-14);
}

// Orthonormality on the sphere: a wrong K_l^m or a wrong Legendre function
// shows as a Gram entry off 0 / 1 (the signs are the test above's).
TEST(SphericalHarmonics, TextbookBasisIsOrthonormal) {
  constexpr int kTheta = 400, kPhi = 64;  // phi: exact for these trigonometric degrees
  double gram[16][16] = {};
  for (int i = 0; i < kTheta; ++i) {
    // Midpoint rule in cos(theta): error ~1e-5 on these degree-6 products.
    const double ct = -1.0 + (i + 0.5) * 2.0 / kTheta, st = std::sqrt(1.0 - ct * ct);
    for (int j = 0; j < kPhi; ++j) {
      const double phi = (j + 0.5) * 2.0 * std::numbers::pi / kPhi;
      const double dir[3] = {st * std::cos(phi), st * std::sin(phi), ct};
      double basis[16];
      testing::RealShBasis(3, dir, basis);
      const double area = (2.0 / kTheta) * (2.0 * std::numbers::pi / kPhi);
      for (int a = 0; a < 16; ++a)
        for (int b = 0; b < 16; ++b) gram[a][b] += basis[a] * basis[b] * area;
    }
  }
  for (int a = 0; a < 16; ++a)
    for (int b = 0; b < 16; ++b) EXPECT_NEAR(gram[a][b], a == b ? 1.0 : 0.0, 1e-3) << a << "," << b;
}

// Production's basis and colour against the textbook formula, degrees 0-3,
// random directions and coefficients: float evaluation, so 1e-6.
TEST(SphericalHarmonics, ProductionMatchesTextbookFormulaForDegreesZeroToThree) {
  std::mt19937_64 rng(17);
  std::uniform_real_distribution<double> coefficient(-0.4, 0.4);
  double worst_basis = 0.0, worst_colour = 0.0;
  for (int degree = 0; degree <= 3; ++degree) {
    const int k = (degree + 1) * (degree + 1);
    for (int trial = 0; trial < 500; ++trial) {
      double dir[3];
      RandomDirection(rng, dir);
      const float dir_f[3] = {static_cast<float>(dir[0]), static_cast<float>(dir[1]), static_cast<float>(dir[2])};
      // The float direction is the one production sees: evaluate the
      // formula there too.
      const double dir_d[3] = {dir_f[0], dir_f[1], dir_f[2]};
      double expected_basis[16];
      testing::RealShBasis(degree, dir_d, expected_basis);
      float basis[16];
      EvaluateShBasis(degree, dir_f, basis);
      for (int j = 0; j < k; ++j) worst_basis = std::max(worst_basis, std::abs(basis[j] - expected_basis[j]));

      float coefficients[48];
      for (int j = 0; j < 3 * k; ++j) coefficients[j] = static_cast<float>(coefficient(rng));
      float rgb[3];
      EvaluateShColour(coefficients, degree, dir_f, rgb);
      for (int c = 0; c < 3; ++c) {
        double sum = 0.5;
        for (int j = 0; j < k; ++j) sum += expected_basis[j] * coefficients[3 * j + c];
        worst_colour = std::max(worst_colour, std::abs(rgb[c] - std::max(sum, 0.0)));
      }
    }
  }
  EXPECT_LT(worst_basis, 1e-6);
  EXPECT_LT(worst_colour, 1e-6);
}

}  // namespace
}  // namespace ugs
