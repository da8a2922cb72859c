// The per-view Jacobian of one Gaussian: derivatives of the quantities the
// blending reads (2D mean, conic, opacity, colour, depth) with respect to the
// Gaussian's raw stored parameters and to the camera pose. The backward pass
// (rasterizer_backward.h) applies its transpose to per-Gaussian gradients;
// the Fisher accumulation (mapper/fisher.h) uses it as G in diag(G^T M G).
//
// Exact derivatives of the forward's real-valued functions (projection.cc,
// spherical_harmonics.cc), evaluated in double at the stored floats; the
// forward's discrete decisions are taken as it takes them, in float: the
// tx/tz and ty/tz clamp (a clamped coordinate gets no gradient), the colour's
// clamp at 0 (no gradient), a zero quaternion read as the identity (no
// gradient).
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstddef>

#include "ugs/formats/gaussians.h"
#include "ugs/render/projection.h"
#include "ugs/render/rasterizer.h"

namespace ugs {

// One Gaussian's per-view quantities, in this order.
enum ViewQuantity : int {
  kViewMeanX,    // u, pixels
  kViewMeanY,    // v, pixels
  kViewConicA,   // inverse 2D covariance (a, b, c): power = -(a dx^2 + c dy^2) / 2 - b dx dy
  kViewConicB,
  kViewConicC,
  kViewOpacity,  // sigmoid(logit)
  kViewRed,      // SH colour, clamped at 0
  kViewGreen,
  kViewBlue,
  kViewDepth,    // view-space z
  kNumViewQuantities,
};

// The raw parameters every Gaussian has, in this order (the Fisher CSV's
// columns); higher SH coefficients are handled apart (ViewJacobian).
enum BaseParameter : int {
  kParamMeanX, kParamMeanY, kParamMeanZ,
  kParamLogScale0, kParamLogScale1, kParamLogScale2,
  kParamRotW, kParamRotX, kParamRotY, kParamRotZ,  // unnormalised quaternion
  kParamOpacityLogit,
  kParamDcRed, kParamDcGreen, kParamDcBlue,        // SH coefficient k = 0
  kNumBaseParameters,
};

// The camera pose perturbation: cam_from_world <- Exp(delta) * cam_from_world,
// delta = (omega, v), omega a rotation vector and v a translation, both in
// the camera frame. To first order a camera point moves by omega x p + v.
inline constexpr int kPoseDimension = 6;

struct ViewJacobian {
  // base(q, k) = d quantity q / d base parameter k.
  Eigen::Matrix<double, kNumViewQuantities, kNumBaseParameters> base;
  // pose(q, j) = d quantity q / d delta_j; zero unless requested.
  Eigen::Matrix<double, kNumViewQuantities, kPoseDimension> pose;
  // Higher SH: d colour_c / d sh[k][c] = sh_basis[k] * colour_slope[c] for
  // 1 <= k < num_sh_coefficients (the coefficients the forward uses); every
  // other coefficient has no effect. sh_basis[0] * colour_slope[c] is the
  // f_dc column of base.
  std::array<double, 16> sh_basis{};
  int num_sh_coefficients = 1;
  std::array<double, 3> colour_slope{};  // 1, or 0 where the colour is clamped
};

// Gaussian i's Jacobian in the view. Precondition: ProjectGaussian(cloud, i,
// camera, options, ...) returned true (the Gaussian is not culled).
void ComputeViewJacobian(const GaussianCloud& cloud, std::size_t i, const ProjectionCamera& camera,
                         const RenderOptions& options, bool with_pose, ViewJacobian* out);

}  // namespace ugs
