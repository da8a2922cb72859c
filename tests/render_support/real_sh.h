// Real spherical harmonics from the textbook definition, for checking the
// renderer's hand-expanded 3DGS polynomials: associated Legendre functions
// P_l^m (with the Condon-Shortley phase) by their three-term recurrence,
// normalised by K_l^m = sqrt((2l+1)/(4 pi) (l-m)!/(l+m)!), and
//   Y_l^m = sqrt(2) K_l^m cos(m phi) P_l^m(cos theta)      m > 0
//   Y_l^0 = K_l^0 P_l^0(cos theta)
//   Y_l^m = sqrt(2) K_l^|m| sin(|m| phi) P_l^|m|(cos theta)  m < 0
// with cos theta = z, phi = atan2(y, x). 3DGS orders each band m = -l..l
// (index l^2 + l + m); with the Condon-Shortley phase this is exactly its
// sign convention (C1 (-y, z, -x), ...).
#pragma once

namespace ugs::testing {

// Y_l^m at the unit direction dir, 0 <= l, |m| <= l.
double RealSphericalHarmonic(int l, int m, const double dir[3]);

// The (degree + 1)^2 basis values in 3DGS order.
void RealShBasis(int degree, const double dir[3], double* basis);

}  // namespace ugs::testing
