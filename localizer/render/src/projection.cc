#include "ugs/render/projection.h"

#include <algorithm>
#include <cmath>

#include "ugs/render/splat_math.h"

namespace ugs {

ProjectionCamera MakeProjectionCamera(const PinholeCamera& camera, const Rigid3d& cam_from_world,
                                      double near_plane) {
  ProjectionCamera out;
  const Eigen::Matrix3d rotation = cam_from_world.rotation.toRotationMatrix();
  const Eigen::Vector3d centre = CameraCentreInWorld(cam_from_world);
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) out.rotation[r * 3 + c] = static_cast<float>(rotation(r, c));
    out.translation[r] = static_cast<float>(cam_from_world.translation[r]);
    out.centre[r] = static_cast<float>(centre[r]);
  }
  out.fx = static_cast<float>(camera.fx);
  out.fy = static_cast<float>(camera.fy);
  out.cx = static_cast<float>(camera.cx);
  out.cy = static_cast<float>(camera.cy);
  out.width = camera.width;
  out.height = camera.height;
  // The image spans [-0.5, W - 0.5]; INRIA clamps at 1.3 tan(fov/2), i.e. the
  // image edge plus 0.3 of the half field of view on each side.
  const double half_tan_x = 0.5 * camera.width / camera.fx;
  const double half_tan_y = 0.5 * camera.height / camera.fy;
  out.lim_x_neg = static_cast<float>((camera.cx + 0.5) / camera.fx + 0.3 * half_tan_x);
  out.lim_x_pos = static_cast<float>((camera.width - 0.5 - camera.cx) / camera.fx + 0.3 * half_tan_x);
  out.lim_y_neg = static_cast<float>((camera.cy + 0.5) / camera.fy + 0.3 * half_tan_y);
  out.lim_y_pos = static_cast<float>((camera.height - 0.5 - camera.cy) / camera.fy + 0.3 * half_tan_y);
  out.near_plane = static_cast<float>(near_plane);
  return out;
}

namespace {

// Sigma = R S S^T R^T from log-scales and an unnormalised quaternion (w x y z);
// returns the upper triangle (xx xy xz yy yz zz).
void Covariance3d(const float* log_scale, const float* quaternion, float cov[6]) {
  const float s[3] = {std::exp(log_scale[0]), std::exp(log_scale[1]), std::exp(log_scale[2])};
  float w = quaternion[0], x = quaternion[1], y = quaternion[2], z = quaternion[3];
  const float norm = std::sqrt(w * w + x * x + y * y + z * z);
  const float inv = norm > 0.0f ? 1.0f / norm : 0.0f;
  w *= inv, x *= inv, y *= inv, z *= inv;
  if (norm == 0.0f) w = 1.0f;  // a zero quaternion is read as the identity
  const float r[3][3] = {
      {1.f - 2.f * (y * y + z * z), 2.f * (x * y - w * z), 2.f * (x * z + w * y)},
      {2.f * (x * y + w * z), 1.f - 2.f * (x * x + z * z), 2.f * (y * z - w * x)},
      {2.f * (x * z - w * y), 2.f * (y * z + w * x), 1.f - 2.f * (x * x + y * y)}};
  float m[3][3];  // M = R S
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) m[i][j] = r[i][j] * s[j];
  int k = 0;
  for (int i = 0; i < 3; ++i)
    for (int j = i; j < 3; ++j) cov[k++] = m[i][0] * m[j][0] + m[i][1] * m[j][1] + m[i][2] * m[j][2];
}

// EWA: J W Sigma W^T J^T with the clamped Jacobian, plus the dilation.
void Covariance2d(const float p_cam[3], const float cov3d[6], const ProjectionCamera& camera,
                  float dilation, float* a, float* b, float* c) {
  const float tz = p_cam[2];
  const float tx = std::clamp(p_cam[0] / tz, -camera.lim_x_neg, camera.lim_x_pos) * tz;
  const float ty = std::clamp(p_cam[1] / tz, -camera.lim_y_neg, camera.lim_y_pos) * tz;
  const float j00 = camera.fx / tz, j02 = -camera.fx * tx / (tz * tz);
  const float j11 = camera.fy / tz, j12 = -camera.fy * ty / (tz * tz);
  const float* w = camera.rotation;
  // T = J W (2x3).
  float t[2][3];
  for (int k = 0; k < 3; ++k) {
    t[0][k] = j00 * w[0 * 3 + k] + j02 * w[2 * 3 + k];
    t[1][k] = j11 * w[1 * 3 + k] + j12 * w[2 * 3 + k];
  }
  const float sigma[3][3] = {{cov3d[0], cov3d[1], cov3d[2]},
                             {cov3d[1], cov3d[3], cov3d[4]},
                             {cov3d[2], cov3d[4], cov3d[5]}};
  float ts[2][3];  // T Sigma
  for (int i = 0; i < 2; ++i)
    for (int k = 0; k < 3; ++k)
      ts[i][k] = t[i][0] * sigma[0][k] + t[i][1] * sigma[1][k] + t[i][2] * sigma[2][k];
  *a = ts[0][0] * t[0][0] + ts[0][1] * t[0][1] + ts[0][2] * t[0][2] + dilation;
  *b = ts[0][0] * t[1][0] + ts[0][1] * t[1][1] + ts[0][2] * t[1][2];
  *c = ts[1][0] * t[1][0] + ts[1][1] * t[1][1] + ts[1][2] * t[1][2] + dilation;
}

float Sigmoid(float x) { return 1.0f / (1.0f + std::exp(-x)); }

}  // namespace

bool ProjectGaussian(const GaussianCloud& cloud, std::size_t i, const ProjectionCamera& camera,
                     const RenderOptions& options, ProjectedGaussian* out) {
  const float* p = &cloud.means[3 * i];
  const float* r = camera.rotation;
  float p_cam[3];
  for (int k = 0; k < 3; ++k)
    p_cam[k] = r[k * 3 + 0] * p[0] + r[k * 3 + 1] * p[1] + r[k * 3 + 2] * p[2] + camera.translation[k];
  if (!(p_cam[2] > camera.near_plane)) return false;

  const float opacity = Sigmoid(cloud.opacity_logits[i]);
  if (options.extent == FootprintExtent::kOpacityAware && opacity < kMinAlpha) return false;

  float cov3d[6];
  Covariance3d(&cloud.log_scales[3 * i], &cloud.rotations[4 * i], cov3d);
  float a, b, c;
  Covariance2d(p_cam, cov3d, camera, options.covariance_dilation, &a, &b, &c);
  const float det = a * c - b * b;
  if (!(det > 0.0f)) return false;
  const float det_inv = 1.0f / det;

  const float mid = 0.5f * (a + c);
  const float lambda_max = mid + std::sqrt(std::max(0.1f, mid * mid - det));
  float extent = 3.0f;
  if (options.extent == FootprintExtent::kOpacityAware)
    extent = std::min(3.33f, std::sqrt(2.0f * std::log(opacity / kMinAlpha)));
  const float radius = std::ceil(extent * std::sqrt(lambda_max));
  if (!(radius > 0.0f)) return false;

  const float u = camera.fx * p_cam[0] / p_cam[2] + camera.cx;
  const float v = camera.fy * p_cam[1] / p_cam[2] + camera.cy;
  // Clip in float first: far off-screen Gaussians would overflow int.
  const float x_lo = std::max(std::ceil(u - radius), 0.0f);
  const float x_hi = std::min(std::floor(u + radius), static_cast<float>(camera.width - 1));
  const float y_lo = std::max(std::ceil(v - radius), 0.0f);
  const float y_hi = std::min(std::floor(v + radius), static_cast<float>(camera.height - 1));
  if (!(x_lo <= x_hi && y_lo <= y_hi)) return false;

  out->mean_x = u;
  out->mean_y = v;
  out->cov_a = a;
  out->cov_b = b;
  out->cov_c = c;
  out->conic_a = c * det_inv;
  out->conic_b = -b * det_inv;
  out->conic_c = a * det_inv;
  out->opacity = opacity;
  out->depth = p_cam[2];
  out->radius = radius;
  out->x_min = static_cast<int32_t>(x_lo);
  out->x_max = static_cast<int32_t>(x_hi);
  out->y_min = static_cast<int32_t>(y_lo);
  out->y_max = static_cast<int32_t>(y_hi);
  return true;
}

}  // namespace ugs
