#include "render_support/real_sh.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <numbers>

namespace ugs::testing {
namespace {

// P_l^m(x), m >= 0, with the Condon-Shortley phase (-1)^m:
// P_m^m = (-1)^m (2m-1)!! (1-x^2)^(m/2), P_{m+1}^m = x (2m+1) P_m^m,
// (l-m) P_l^m = (2l-1) x P_{l-1}^m - (l+m-1) P_{l-2}^m.
double AssociatedLegendre(int l, int m, double x) {
  double p_mm = 1.0;
  const double s = std::sqrt(std::max(0.0, 1.0 - x * x));
  for (int k = 1; k <= m; ++k) p_mm *= -(2.0 * k - 1.0) * s;
  if (l == m) return p_mm;
  double p_prev = p_mm, p = x * (2.0 * m + 1.0) * p_mm;
  for (int n = m + 2; n <= l; ++n) {
    const double next = ((2.0 * n - 1.0) * x * p - (n + m - 1.0) * p_prev) / (n - m);
    p_prev = p;
    p = next;
  }
  return p;
}

double Factorial(int n) { return n <= 1 ? 1.0 : n * Factorial(n - 1); }

double Normalisation(int l, int m) {
  return std::sqrt((2.0 * l + 1.0) / (4.0 * std::numbers::pi) * Factorial(l - m) / Factorial(l + m));
}

}  // namespace

double RealSphericalHarmonic(int l, int m, const double dir[3]) {
  const double phi = std::atan2(dir[1], dir[0]);
  const int am = std::abs(m);
  const double radial = Normalisation(l, am) * AssociatedLegendre(l, am, dir[2]);
  if (m == 0) return radial;
  return std::sqrt(2.0) * radial * (m > 0 ? std::cos(am * phi) : std::sin(am * phi));
}

void RealShBasis(int degree, const double dir[3], double* basis) {
  for (int l = 0; l <= degree; ++l)
    for (int m = -l; m <= l; ++m) basis[l * l + l + m] = RealSphericalHarmonic(l, m, dir);
}

}  // namespace ugs::testing
