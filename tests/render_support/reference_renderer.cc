#include "render_support/reference_renderer.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <utility>
#include <vector>

#include "render_support/real_sh.h"

namespace ugs::testing {
namespace {

// The production thresholds, restated (docs/renderer.md, INRIA 3DGS).
constexpr double kSkipAlpha = 1.0 / 255.0;
constexpr double kCapAlpha = 0.99;
constexpr double kStopTransmittance = 1e-4;

// How far the float renderer's rounding can move a quantity, relative to
// the same computed in double (float epsilon 6e-8, a few dozen operations,
// ample margin); a decision this close to its threshold is ambiguous.
constexpr double kRelativeMargin = 1e-4;

struct Projected {
  double u, v, depth, opacity;
  double conic_a, conic_b, conic_c;
  double radius_lo, radius, radius_hi;  // the radius and its values under the rounding margin
  double position_margin;              // pixels
  double power_margin;                 // per unit of |power|, plus an absolute floor
  bool wholly_ambiguous;               // a cull decision is too close to call
  float rgb[3];
  std::size_t index;
};

Eigen::Matrix3d RotationFromQuaternion(const float* q) {
  double w = q[0], x = q[1], y = q[2], z = q[3];
  const double norm = std::sqrt(w * w + x * x + y * y + z * z);
  if (norm == 0.0) return Eigen::Matrix3d::Identity();  // a zero quaternion reads as the identity
  w /= norm, x /= norm, y /= norm, z /= norm;
  Eigen::Matrix3d r;
  r << 1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),  //
      2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),    //
      2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y);
  return r;
}

// The pinhole Jacobian d(fx X/Z + cx, fy Y/Z + cy)/d(X, Y, Z), with X/Z and
// Y/Z clamped to the image edge plus 0.3 of the half field of view.
Eigen::Matrix<double, 2, 3> PinholeJacobian(const PinholeCamera& camera, const Eigen::Vector3d& p) {
  const double half_x = 0.3 * 0.5 * camera.width / camera.fx, half_y = 0.3 * 0.5 * camera.height / camera.fy;
  const double x = std::clamp(p.x() / p.z(), -(camera.cx + 0.5) / camera.fx - half_x,
                              (camera.width - 0.5 - camera.cx) / camera.fx + half_x);
  const double y = std::clamp(p.y() / p.z(), -(camera.cy + 0.5) / camera.fy - half_y,
                              (camera.height - 0.5 - camera.cy) / camera.fy + half_y);
  Eigen::Matrix<double, 2, 3> j;
  j << camera.fx / p.z(), 0.0, -camera.fx * x / p.z(),  //
      0.0, camera.fy / p.z(), -camera.fy * y / p.z();
  return j;
}

// Near a threshold by the margin: the float renderer may decide either way.
bool Close(double value, double threshold, double margin) { return std::abs(value - threshold) <= margin; }

// Projects Gaussian i; false when it is culled beyond doubt.
bool Project(const GaussianCloud& cloud, std::size_t i, const PinholeCamera& camera, const Rigid3d& cam_from_world,
             const RenderOptions& options, Projected* out) {
  const Eigen::Vector3d mean(cloud.means[3 * i], cloud.means[3 * i + 1], cloud.means[3 * i + 2]);
  const Eigen::Matrix3d w = cam_from_world.rotation.toRotationMatrix();
  const Eigen::Vector3d p = w * mean + cam_from_world.translation;
  // The float z carries a few roundings of the terms of R p + t.
  const double abs_margin = 1e-6 * (1.0 + mean.norm() + cam_from_world.translation.norm());
  out->wholly_ambiguous = Close(p.z(), options.near_plane, abs_margin);
  if (p.z() <= options.near_plane && !out->wholly_ambiguous) return false;
  if (p.z() <= 0.0) return false;

  out->opacity = 1.0 / (1.0 + std::exp(-static_cast<double>(cloud.opacity_logits[i])));
  const bool opacity_aware = options.extent == FootprintExtent::kOpacityAware;
  if (opacity_aware) {
    const bool close = Close(out->opacity, kSkipAlpha, kRelativeMargin * kSkipAlpha);
    out->wholly_ambiguous |= close;
    if (out->opacity < kSkipAlpha && !close) return false;
  }

  const Eigen::Vector3d scale(std::exp(static_cast<double>(cloud.log_scales[3 * i])),
                              std::exp(static_cast<double>(cloud.log_scales[3 * i + 1])),
                              std::exp(static_cast<double>(cloud.log_scales[3 * i + 2])));
  const Eigen::Matrix3d m = RotationFromQuaternion(&cloud.rotations[4 * i]) * scale.asDiagonal();
  const Eigen::Matrix<double, 2, 3> jw = PinholeJacobian(camera, p) * w;
  Eigen::Matrix2d cov = jw * (m * m.transpose()) * jw.transpose();
  cov.diagonal().array() += options.covariance_dilation;
  const double det = cov.determinant();
  if (!(det > 0.0)) return false;
  const double conditioning = cov(0, 0) * cov(1, 1) / det;
  const Eigen::Matrix2d conic = cov.inverse();
  out->conic_a = conic(0, 0);
  out->conic_b = conic(0, 1);
  out->conic_c = conic(1, 1);
  // The float conic divides by det = a c - b^2, which loses conditioning x
  // float epsilon of relative precision: the power inherits it.
  out->power_margin = 4.0 * 6e-8 * conditioning;

  // INRIA's largest eigenvalue, with its floor of 0.1 under the square root.
  const double mid = 0.5 * (cov(0, 0) + cov(1, 1));
  const double lambda_max = mid + std::sqrt(std::max(0.1, mid * mid - det));
  const double extent =
      opacity_aware ? std::min(3.33, std::sqrt(2.0 * std::log(std::max(out->opacity, kSkipAlpha) / kSkipAlpha)))
                    : 3.0;
  const double exact_radius = extent * std::sqrt(lambda_max);
  out->radius = std::ceil(exact_radius);
  out->radius_lo = std::ceil(exact_radius * (1.0 - kRelativeMargin));
  out->radius_hi = std::ceil(exact_radius * (1.0 + kRelativeMargin));
  if (out->radius_hi <= 0.0) return false;

  out->u = camera.fx * p.x() / p.z() + camera.cx;
  out->v = camera.fy * p.y() / p.z() + camera.cy;
  out->position_margin = kRelativeMargin * (0.1 + 1e-2 * (std::abs(out->u) + std::abs(out->v)));
  out->depth = p.z();
  out->index = i;
  return true;
}

void Colour(const GaussianCloud& cloud, std::size_t i, const Eigen::Vector3d& centre, int degree, float rgb[3]) {
  Eigen::Vector3d dir = Eigen::Vector3d(cloud.means[3 * i], cloud.means[3 * i + 1], cloud.means[3 * i + 2]) - centre;
  dir.normalize();
  double basis[16];
  RealShBasis(degree, dir.data(), basis);
  const int k = cloud.num_sh_coefficients();
  const float* coefficients = &cloud.sh[i * k * 3];
  for (int c = 0; c < 3; ++c) {
    double sum = 0.5;
    for (int j = 0; j < (degree + 1) * (degree + 1); ++j) sum += basis[j] * coefficients[3 * j + c];
    rgb[c] = static_cast<float>(std::max(sum, 0.0));
  }
}

// Whether pixel (x, y) lies in the Gaussian's square (|d| <= radius on both
// axes); *ambiguous when the float renderer's square may differ there.
bool InSquare(const Projected& g, int x, int y, bool* ambiguous) {
  const double dx = std::abs(x - g.u), dy = std::abs(y - g.v), d = std::max(dx, dy);
  *ambiguous = d > g.radius_lo - g.position_margin && d <= g.radius_hi + g.position_margin;
  return d <= (*ambiguous ? g.radius_hi + g.position_margin : g.radius);
}

struct PixelResult {
  double colour[3] = {0, 0, 0};
  double transmittance = 1.0, weight_sum = 0.0, depth_sum = 0.0, median = 0.0;
  uint32_t contributors = 0;
  bool ambiguous = false;
};

PixelResult BlendPixel(const std::vector<Projected>& sorted, int x, int y, const ExtraChannels& extra,
                       float* extra_out) {
  PixelResult r;
  double last_depth = -1.0;
  for (const Projected& g : sorted) {
    bool edge = false;
    const bool in = InSquare(g, x, y, &edge);
    if (!in) continue;
    const double dx = g.u - x, dy = g.v - y;
    const double power = -0.5 * (g.conic_a * dx * dx + g.conic_c * dy * dy) - g.conic_b * dx * dy;
    const double alpha = std::min(kCapAlpha, g.opacity * std::exp(power));
    const double power_margin = g.power_margin * (1.0 + std::abs(power)) + 1e-5;
    const bool skip_close = Close(power, std::log(kSkipAlpha / g.opacity), power_margin);
    if (alpha < kSkipAlpha && !skip_close) continue;
    // Edges and the 1/255 skip only matter for a Gaussian that reaches 1/255 here.
    r.ambiguous |= skip_close || edge || g.wholly_ambiguous;
    if (alpha < kSkipAlpha) continue;
    const double next_t = r.transmittance * (1.0 - alpha);
    r.ambiguous |= Close(next_t, kStopTransmittance, kRelativeMargin * 10 * kStopTransmittance);
    if (next_t < kStopTransmittance) break;
    r.ambiguous |= last_depth >= 0.0 && g.depth != last_depth && g.depth - last_depth < 1e-5 * g.depth;
    last_depth = g.depth;
    const double weight = alpha * r.transmittance;
    for (int c = 0; c < 3; ++c) r.colour[c] += weight * g.rgb[c];
    r.depth_sum += weight * g.depth;
    r.weight_sum += weight;
    for (int c = 0; c < extra.count; ++c) extra_out[c] += static_cast<float>(weight * extra.values[g.index * extra.count + c]);
    if (r.transmittance > 0.5 && next_t <= 0.5) r.median = g.depth;
    r.ambiguous |= Close(next_t, 0.5, 1e-4) || Close(r.transmittance, 0.5, 1e-4);
    ++r.contributors;
    r.transmittance = next_t;
  }
  return r;
}

}  // namespace

ReferenceImage ReferenceRenderWithMargins(const GaussianCloud& cloud, const PinholeCamera& camera,
                                          const Rigid3d& cam_from_world, const RenderOptions& options,
                                          const ExtraChannels& extra) {
  const int sh_degree = options.sh_degree < 0 ? cloud.sh_degree : std::min(options.sh_degree, cloud.sh_degree);
  const Eigen::Vector3d centre = -(cam_from_world.rotation.conjugate() * cam_from_world.translation);
  std::vector<Projected> visible;
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    Projected g;
    if (!Project(cloud, i, camera, cam_from_world, options, &g)) continue;
    Colour(cloud, i, centre, sh_degree, g.rgb);
    visible.push_back(g);
  }
  std::sort(visible.begin(), visible.end(), [](const Projected& a, const Projected& b) {
    return std::make_pair(a.depth, a.index) < std::make_pair(b.depth, b.index);
  });

  ReferenceImage image;
  RenderResult& out = image.result;
  out.width = camera.width;
  out.height = camera.height;
  const std::size_t pixels = static_cast<std::size_t>(camera.width) * camera.height;
  out.rgb.assign(3 * pixels, 0.f);
  out.alpha.assign(pixels, 0.f);
  out.depth.assign(pixels, 0.f);
  out.depth_median.assign(pixels, 0.f);
  out.n_contrib.assign(pixels, 0);
  out.num_extra = extra.count;
  out.extra.assign(pixels * extra.count, 0.f);
  image.ambiguous.assign(pixels, 0);
  for (int y = 0; y < camera.height; ++y) {
    for (int x = 0; x < camera.width; ++x) {
      const std::size_t p = static_cast<std::size_t>(y) * camera.width + x;
      const PixelResult r = BlendPixel(visible, x, y, extra, out.extra.data() + p * extra.count);
      for (int c = 0; c < 3; ++c)
        out.rgb[3 * p + c] = static_cast<float>(r.colour[c] + r.transmittance * options.background[c]);
      out.alpha[p] = static_cast<float>(1.0 - r.transmittance);
      out.depth[p] = r.weight_sum > 0.0 ? static_cast<float>(r.depth_sum / r.weight_sum) : 0.f;
      out.depth_median[p] = static_cast<float>(r.median);
      out.n_contrib[p] = r.contributors;
      image.ambiguous[p] = r.ambiguous;
      image.num_ambiguous += r.ambiguous;
    }
  }
  return image;
}

RenderResult ReferenceRender(const GaussianCloud& cloud, const PinholeCamera& camera,
                             const Rigid3d& cam_from_world, const RenderOptions& options,
                             const ExtraChannels& extra) {
  return ReferenceRenderWithMargins(cloud, camera, cam_from_world, options, extra).result;
}

}  // namespace ugs::testing
