// View-dependent colour from real spherical harmonics, degree 0..3, with the
// 3DGS constants and sign conventions.
#pragma once

namespace ugs {

// coefficients: K = (degree+1)^2 RGB triples, coefficient-major
// (coefficients[k * 3 + c]); dir: unit vector from the camera centre to the
// Gaussian. Writes 0.5 + sum_k Y_k(dir) c_k, clamped to >= 0 (as 3DGS).
void EvaluateShColour(const float* coefficients, int degree, const float dir[3], float rgb[3]);

// The basis Y_0 .. Y_{K-1} at dir, as EvaluateShColour weighs the
// coefficients (for fitting coefficients to observed colours).
void EvaluateShBasis(int degree, const float dir[3], float* basis);

}  // namespace ugs
