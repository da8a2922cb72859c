#include "ugs/render/spherical_harmonics.h"

#include <algorithm>

namespace ugs {
namespace {

// Real SH basis constants as in the INRIA 3DGS rasterizer (forward.cu).
constexpr float kC0 = 0.28209479177387814f;
constexpr float kC1 = 0.4886025119029199f;
constexpr float kC2[5] = {1.0925484305920792f, -1.0925484305920792f, 0.31539156525252005f,
                          -1.0925484305920792f, 0.5462742152960396f};
constexpr float kC3[7] = {-0.5900435899266435f, 2.890611442640554f,  -0.4570457994644658f,
                          0.3731763325901154f,  -0.4570457994644658f, 1.445305721320277f,
                          -0.5900435899266435f};

// Fills basis[0..K-1] for the given degree.
void ShBasis(int degree, float x, float y, float z, float* basis) {
  basis[0] = kC0;
  if (degree < 1) return;
  basis[1] = -kC1 * y;
  basis[2] = kC1 * z;
  basis[3] = -kC1 * x;
  if (degree < 2) return;
  const float xx = x * x, yy = y * y, zz = z * z;
  const float xy = x * y, yz = y * z, xz = x * z;
  basis[4] = kC2[0] * xy;
  basis[5] = kC2[1] * yz;
  basis[6] = kC2[2] * (2.0f * zz - xx - yy);
  basis[7] = kC2[3] * xz;
  basis[8] = kC2[4] * (xx - yy);
  if (degree < 3) return;
  basis[9] = kC3[0] * y * (3.0f * xx - yy);
  basis[10] = kC3[1] * xy * z;
  basis[11] = kC3[2] * y * (4.0f * zz - xx - yy);
  basis[12] = kC3[3] * z * (2.0f * zz - 3.0f * xx - 3.0f * yy);
  basis[13] = kC3[4] * x * (4.0f * zz - xx - yy);
  basis[14] = kC3[5] * z * (xx - yy);
  basis[15] = kC3[6] * x * (xx - 3.0f * yy);
}

}  // namespace

void EvaluateShBasis(int degree, const float dir[3], float* basis) { ShBasis(degree, dir[0], dir[1], dir[2], basis); }

void EvaluateShColour(const float* coefficients, int degree, const float dir[3], float rgb[3]) {
  float basis[16];
  ShBasis(degree, dir[0], dir[1], dir[2], basis);
  const int num_coefficients = (degree + 1) * (degree + 1);
  for (int c = 0; c < 3; ++c) {
    float sum = 0.0f;
    for (int k = 0; k < num_coefficients; ++k) sum += basis[k] * coefficients[k * 3 + c];
    rgb[c] = std::max(sum + 0.5f, 0.0f);
  }
}

}  // namespace ugs
