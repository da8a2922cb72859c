#include "ugs/gradients/projection_jacobian.h"

#include <algorithm>
#include <cmath>

#include "ugs/render/internal/tile_lists.h"

namespace ugs {
namespace {

using Mat3 = Eigen::Matrix3d;
using Vec3 = Eigen::Vector3d;
using Mat23 = Eigen::Matrix<double, 2, 3>;

// Real SH basis of spherical_harmonics.cc (3DGS constants and signs) with its
// gradient: each Y_k is a polynomial in the direction's components, so the
// gradient is taken treating them as independent; the normalisation's
// Jacobian is applied by the caller.
constexpr double kC0 = 0.28209479177387814;
constexpr double kC1 = 0.4886025119029199;
constexpr double kC2[5] = {1.0925484305920792, -1.0925484305920792, 0.31539156525252005, -1.0925484305920792,
                           0.5462742152960396};
constexpr double kC3[7] = {-0.5900435899266435, 2.890611442640554, -0.4570457994644658, 0.3731763325901154,
                           -0.4570457994644658, 1.445305721320277, -0.5900435899266435};

void ShBasisAndGradient(int degree, const Vec3& d, double* basis, Vec3* gradient) {
  const double x = d.x(), y = d.y(), z = d.z();
  basis[0] = kC0;
  gradient[0].setZero();
  if (degree < 1) return;
  basis[1] = -kC1 * y, gradient[1] = Vec3(0, -kC1, 0);
  basis[2] = kC1 * z, gradient[2] = Vec3(0, 0, kC1);
  basis[3] = -kC1 * x, gradient[3] = Vec3(-kC1, 0, 0);
  if (degree < 2) return;
  const double xx = x * x, yy = y * y, zz = z * z;
  basis[4] = kC2[0] * x * y, gradient[4] = kC2[0] * Vec3(y, x, 0);
  basis[5] = kC2[1] * y * z, gradient[5] = kC2[1] * Vec3(0, z, y);
  basis[6] = kC2[2] * (2 * zz - xx - yy), gradient[6] = kC2[2] * Vec3(-2 * x, -2 * y, 4 * z);
  basis[7] = kC2[3] * x * z, gradient[7] = kC2[3] * Vec3(z, 0, x);
  basis[8] = kC2[4] * (xx - yy), gradient[8] = kC2[4] * Vec3(2 * x, -2 * y, 0);
  if (degree < 3) return;
  basis[9] = kC3[0] * y * (3 * xx - yy), gradient[9] = kC3[0] * Vec3(6 * x * y, 3 * xx - 3 * yy, 0);
  basis[10] = kC3[1] * x * y * z, gradient[10] = kC3[1] * Vec3(y * z, x * z, x * y);
  basis[11] = kC3[2] * y * (4 * zz - xx - yy),
  gradient[11] = kC3[2] * Vec3(-2 * x * y, 4 * zz - xx - 3 * yy, 8 * y * z);
  basis[12] = kC3[3] * z * (2 * zz - 3 * xx - 3 * yy),
  gradient[12] = kC3[3] * Vec3(-6 * x * z, -6 * y * z, 6 * zz - 3 * xx - 3 * yy);
  basis[13] = kC3[4] * x * (4 * zz - xx - yy),
  gradient[13] = kC3[4] * Vec3(4 * zz - 3 * xx - yy, -2 * x * y, 8 * x * z);
  basis[14] = kC3[5] * z * (xx - yy), gradient[14] = kC3[5] * Vec3(2 * x * z, -2 * y * z, xx - yy);
  basis[15] = kC3[6] * x * (xx - 3 * yy), gradient[15] = kC3[6] * Vec3(3 * xx - 3 * yy, -6 * x * y, 0);
}

Mat3 Skew(const Vec3& v) {
  Mat3 m;
  m << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return m;
}

// Rotation of a unit quaternion (w x y z), as projection.cc, and its
// derivatives with respect to the four components.
Mat3 RotationOf(double w, double x, double y, double z) {
  Mat3 r;
  r << 1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
       2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
       2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y);
  return r;
}
std::array<Mat3, 4> RotationDerivatives(double w, double x, double y, double z) {
  std::array<Mat3, 4> d;
  d[0] << 0, -z, y, z, 0, -x, -y, x, 0;
  d[1] << 0, y, z, y, -2 * x, -w, z, w, -2 * x;
  d[2] << -2 * y, x, w, x, 0, z, -w, z, -2 * y;
  d[3] << -2 * z, -w, x, w, -2 * z, y, x, y, 0;
  for (Mat3& m : d) m *= 2.0;
  return d;
}

// The camera point in float exactly as ProjectGaussian computes it, for the
// forward's clamp decisions.
void CameraPointAsForward(const float* p, const ProjectionCamera& camera, float p_cam[3]) {
  const float* r = camera.rotation;
  for (int k = 0; k < 3; ++k)
    p_cam[k] = r[k * 3 + 0] * p[0] + r[k * 3 + 1] * p[1] + r[k * 3 + 2] * p[2] + camera.translation[k];
}

// The Gaussian's 3D covariance and its derivatives with respect to the
// log-scales and the raw quaternion, contracted with the 2D projection T
// (cov2d = T Sigma T^T): returns d(a, b, c) / d(log_s) (3x3) and / d(q) (3x4).
struct CovarianceJacobian {
  Mat3 sigma;
  Mat3 d_log_scale;                       // columns: log_scale 0..2
  Eigen::Matrix<double, 3, 4> d_rotation; // columns: w x y z (raw)
};

CovarianceJacobian CovarianceJacobianOf(const float* log_scale, const float* quaternion, const Mat23& t) {
  const Vec3 s2(std::exp(2.0 * log_scale[0]), std::exp(2.0 * log_scale[1]), std::exp(2.0 * log_scale[2]));
  Eigen::Vector4d q(quaternion[0], quaternion[1], quaternion[2], quaternion[3]);
  const double norm = q.norm();
  // The forward reads a zero quaternion as the identity: constant, no gradient.
  const Eigen::Vector4d qn = norm > 0 ? Eigen::Vector4d(q / norm) : Eigen::Vector4d(1, 0, 0, 0);
  const Mat3 r = RotationOf(qn[0], qn[1], qn[2], qn[3]);

  CovarianceJacobian out;
  out.sigma = r * s2.asDiagonal() * r.transpose();
  // With P = T R: a = sum_j s2_j P0j^2, b = sum_j s2_j P0j P1j, c = sum_j s2_j P1j^2.
  const Mat23 p = t * r;
  for (int j = 0; j < 3; ++j)
    out.d_log_scale.col(j) = 2.0 * s2[j] * Vec3(p(0, j) * p(0, j), p(0, j) * p(1, j), p(1, j) * p(1, j));
  Eigen::Matrix<double, 3, 4> d_unit;
  const std::array<Mat3, 4> dr = RotationDerivatives(qn[0], qn[1], qn[2], qn[3]);
  for (int k = 0; k < 4; ++k) {
    const Mat23 dp = t * dr[k];
    Vec3 d = Vec3::Zero();
    for (int j = 0; j < 3; ++j) {
      d[0] += 2.0 * s2[j] * p(0, j) * dp(0, j);
      d[1] += s2[j] * (dp(0, j) * p(1, j) + p(0, j) * dp(1, j));
      d[2] += 2.0 * s2[j] * p(1, j) * dp(1, j);
    }
    d_unit.col(k) = d;
  }
  // Normalisation: d qn / d q = (I - qn qn^T) / |q|.
  if (norm > 0)
    out.d_rotation = d_unit * (Eigen::Matrix4d::Identity() - qn * qn.transpose()) / norm;
  else
    out.d_rotation.setZero();
  return out;
}

// d(conic a, b, c) / d(cov a, b, c) for conic = (c, -b, a) / (a c - b^2).
Mat3 ConicJacobian(double a, double b, double c) {
  const double det = a * c - b * b;
  const double inv2 = 1.0 / (det * det);
  Mat3 m;
  m << -c * c, 2 * b * c, -b * b,
       b * c, -(det + 2 * b * b), a * b,
       -b * b, 2 * a * b, -a * a;
  return m * inv2;
}

}  // namespace

void ComputeViewJacobian(const GaussianCloud& cloud, std::size_t i, const ProjectionCamera& camera,
                         const RenderOptions& options, bool with_pose, ViewJacobian* out) {
  ViewJacobian& jac = *out;
  jac.base.setZero();
  jac.pose.setZero();
  const float* mean = &cloud.means[3 * i];
  Mat3 w;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) w(r, c) = camera.rotation[r * 3 + c];
  const Vec3 t(camera.translation[0], camera.translation[1], camera.translation[2]);
  const Vec3 p(mean[0], mean[1], mean[2]);
  const Vec3 pc = w * p + t;
  const double x = pc.x(), y = pc.y(), z = pc.z(), z2 = z * z, z3 = z2 * z;
  const double fx = camera.fx, fy = camera.fy;

  // 2D mean u = fx x / z + cx, v = fy y / z + cy; depth z.
  Mat23 d_uv_pc;
  d_uv_pc << fx / z, 0, -fx * x / z2, 0, fy / z, -fy * y / z2;

  // The EWA Jacobian J with the forward's clamp of x/z and y/z: a clamped
  // ratio is the constant limit, so J02 = -fx r / z depends on z alone.
  float pcf[3];
  CameraPointAsForward(mean, camera, pcf);
  const float rxf = pcf[0] / pcf[2], ryf = pcf[1] / pcf[2];
  const bool clamped_x = rxf < -camera.lim_x_neg || rxf > camera.lim_x_pos;
  const bool clamped_y = ryf < -camera.lim_y_neg || ryf > camera.lim_y_pos;
  const double rx = std::clamp<double>(x / z, -camera.lim_x_neg, camera.lim_x_pos);
  const double ry = std::clamp<double>(y / z, -camera.lim_y_neg, camera.lim_y_pos);
  Mat23 j;
  j << fx / z, 0, -fx * rx / z, 0, fy / z, -fy * ry / z;
  const Vec3 d_j00(0, 0, -fx / z2), d_j11(0, 0, -fy / z2);
  const Vec3 d_j02 = clamped_x ? Vec3(0, 0, fx * rx / z2) : Vec3(-fx / z2, 0, 2 * fx * x / z3);
  const Vec3 d_j12 = clamped_y ? Vec3(0, 0, fy * ry / z2) : Vec3(0, -fy / z2, 2 * fy * y / z3);
  const Mat23 proj = j * w;  // T = J W

  const CovarianceJacobian cov = CovarianceJacobianOf(&cloud.log_scales[3 * i], &cloud.rotations[4 * i], proj);
  const Vec3 st0 = cov.sigma * proj.row(0).transpose(), st1 = cov.sigma * proj.row(1).transpose();
  const double a = proj.row(0).dot(st0) + options.covariance_dilation;
  const double b = proj.row(0).dot(st1);
  const double c = proj.row(1).dot(st1) + options.covariance_dilation;
  // d(a, b, c) for a change dT of T: da = 2 St0.dT0, db = St1.dT0 + St0.dT1, dc = 2 St1.dT1.
  const auto d_cov = [&](const Mat23& dt) {
    return Vec3(2 * st0.dot(dt.row(0)), st1.dot(dt.row(0)) + st0.dot(dt.row(1)), 2 * st1.dot(dt.row(1)));
  };
  Mat3 d_cov_pc;
  for (int m = 0; m < 3; ++m) {
    Mat23 dj;
    dj << d_j00[m], 0, d_j02[m], 0, d_j11[m], d_j12[m];
    d_cov_pc.col(m) = d_cov(dj * w);
  }
  const Mat3 d_conic_cov = ConicJacobian(a, b, c);

  // Colour: SH in the direction d = (p - centre) / |p - centre|, clamped at 0.
  const int degree = render_internal::UsedShDegree(cloud, options);
  jac.num_sh_coefficients = NumShCoefficients(degree);
  float rgb[3];
  render_internal::ForwardColour(cloud, i, camera, degree, rgb);
  for (int ch = 0; ch < 3; ++ch) jac.colour_slope[ch] = rgb[ch] > 0.0f ? 1.0 : 0.0;
  const Vec3 centre(camera.centre[0], camera.centre[1], camera.centre[2]);
  const Vec3 view = p - centre;
  const double view_norm = view.norm();
  const Vec3 dir = view / view_norm;
  Vec3 basis_gradient[16];
  ShBasisAndGradient(degree, dir, jac.sh_basis.data(), basis_gradient);
  const float* coefficients = &cloud.sh[i * cloud.num_sh_coefficients() * 3];
  const Mat3 d_dir_p = (Mat3::Identity() - dir * dir.transpose()) / view_norm;
  Mat3 d_colour_p;  // rows r g b
  for (int ch = 0; ch < 3; ++ch) {
    Vec3 g = Vec3::Zero();
    for (int k = 1; k < jac.num_sh_coefficients; ++k) g += coefficients[k * 3 + ch] * basis_gradient[k];
    d_colour_p.row(ch) = jac.colour_slope[ch] * (d_dir_p * g).transpose();  // d_dir_p is symmetric
  }

  const double opacity = 1.0 / (1.0 + std::exp(-static_cast<double>(cloud.opacity_logits[i])));

  jac.base.block<2, 3>(kViewMeanX, kParamMeanX) = d_uv_pc * w;
  jac.base.block<3, 3>(kViewConicA, kParamMeanX) = d_conic_cov * d_cov_pc * w;
  jac.base.block<3, 3>(kViewConicA, kParamLogScale0) = d_conic_cov * cov.d_log_scale;
  jac.base.block<3, 4>(kViewConicA, kParamRotW) = d_conic_cov * cov.d_rotation;
  jac.base(kViewOpacity, kParamOpacityLogit) = opacity * (1.0 - opacity);
  jac.base.block<3, 3>(kViewRed, kParamMeanX) = d_colour_p;
  for (int ch = 0; ch < 3; ++ch) jac.base(kViewRed + ch, kParamDcRed + ch) = kC0 * jac.colour_slope[ch];
  jac.base.block<1, 3>(kViewDepth, kParamMeanX) = w.row(2);
  if (!with_pose) return;

  // Left perturbation: p_cam += omega x p_cam + v, W += [omega]x W, and the
  // camera centre moves by -R^T v (a rotation about the centre keeps it).
  Eigen::Matrix<double, 3, 6> d_pc_delta;
  d_pc_delta << -Skew(pc), Mat3::Identity();
  Mat3 d_cov_omega;
  for (int k = 0; k < 3; ++k) d_cov_omega.col(k) = d_cov(j * Skew(Vec3::Unit(k)) * w);
  Eigen::Matrix<double, 3, 6> d_cov_delta = d_cov_pc * d_pc_delta;
  d_cov_delta.leftCols<3>() += d_cov_omega;
  jac.pose.block<2, 6>(kViewMeanX, 0) = d_uv_pc * d_pc_delta;
  jac.pose.block<3, 6>(kViewConicA, 0) = d_conic_cov * d_cov_delta;
  jac.pose.block<3, 3>(kViewRed, 3) = d_colour_p * w.transpose();
  jac.pose.block<1, 6>(kViewDepth, 0) = d_pc_delta.row(2);
}

}  // namespace ugs
