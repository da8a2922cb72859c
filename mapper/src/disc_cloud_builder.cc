#include "ugs/mapper/disc_cloud_builder.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

namespace ugs {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Draw indices within one disc's random stream.
enum DiscDraw : std::uint64_t {
  kJitterU = 0,
  kJitterV,
  kScaleU,
  kScaleV,
  kSpin,
  kOpacity,
  kShRest = 16,  // normals from here on
};

int CellCount(double extent, double spacing) {
  return std::max(1, static_cast<int>(std::ceil(extent / spacing - 1e-9)));
}

}  // namespace

Eigen::Vector4f QuaternionFromAxes(const Eigen::Vector3d& x_axis, const Eigen::Vector3d& y_axis,
                                   const Eigen::Vector3d& z_axis) {
  Eigen::Matrix3d rotation;
  rotation.col(0) = x_axis;
  rotation.col(1) = y_axis;
  rotation.col(2) = z_axis;
  Eigen::Quaterniond q(rotation);
  q.normalize();
  // One sign for the double cover, so equal rotations give equal bytes.
  if (q.w() < 0) q.coeffs() *= -1.0;
  return Eigen::Vector4f(float(q.w()), float(q.x()), float(q.y()), float(q.z()));
}

DiscCloudBuilder::DiscCloudBuilder(std::uint64_t seed, double spacing, int sh_degree, DiscStyle style)
    : disc_random_(CounterRandom(seed).Key({0xd15c})),
      texture_random_(CounterRandom(seed).Key({0x7e47})),
      spacing_(spacing),
      style_(style) {
  cloud_.sh_degree = sh_degree;
}

int DiscCloudBuilder::AddSurface(const std::string& name) {
  surface_names_.push_back(name);
  return static_cast<int>(surface_names_.size()) - 1;
}

Eigen::Vector3d DiscCloudBuilder::Shade(const SurfacePoint& point, const Eigen::Vector3d& albedo) const {
  const Eigen::Vector3d to_lamp = lamp_ - point.position;
  const double distance = to_lamp.norm();
  const double diffuse = std::max(0.0, point.normal.dot(to_lamp / std::max(distance, 1e-9)));
  // Soft falloff keeps far corners visible: a room lit by a ceiling lamp plus
  // bounce light (the ambient term).
  const double shade = 0.6 + 0.55 * diffuse / (1.0 + 0.08 * distance * distance);
  return (albedo * shade).cwiseMax(0.02).cwiseMin(0.98);
}

void DiscCloudBuilder::AddDisc(int surface, const SurfacePoint& point, std::int64_t key_a, std::int64_t key_b,
                               const SurfaceTexture& texture) {
  const CounterRandom random = disc_random_.Key({surface, key_a, key_b});
  const Eigen::Vector3d colour = Shade(point, texture(point, texture_random_.Key({surface})));

  // Random in-plane spin and mild anisotropy, as an optimiser would leave them.
  const double spin = random.Uniform(kSpin, 0.0, 2.0 * kPi);
  const Eigen::Vector3d axis_a = std::cos(spin) * point.tangent_u + std::sin(spin) * point.tangent_v;
  const Eigen::Vector3d axis_b = -std::sin(spin) * point.tangent_u + std::cos(spin) * point.tangent_v;
  const Eigen::Vector4f q = QuaternionFromAxes(axis_a, axis_b, point.normal);
  const double sigma = style_.tangent_sigma_factor * spacing_;
  const double scale_a = sigma * random.Uniform(kScaleU, 0.85, 1.2);
  const double scale_b = sigma * random.Uniform(kScaleV, 0.85, 1.2);
  const double opacity = random.Uniform(kOpacity, style_.min_opacity, style_.max_opacity);

  for (int c = 0; c < 3; ++c) cloud_.means.push_back(float(point.position[c]));
  cloud_.log_scales.push_back(float(std::log(scale_a)));
  cloud_.log_scales.push_back(float(std::log(scale_b)));
  cloud_.log_scales.push_back(float(std::log(style_.normal_sigma)));
  for (int c = 0; c < 4; ++c) cloud_.rotations.push_back(q[c]);
  cloud_.opacity_logits.push_back(float(std::log(opacity / (1.0 - opacity))));
  for (int c = 0; c < 3; ++c) cloud_.sh.push_back(float((colour[c] - 0.5) / kShC0));
  const int rest = 3 * (cloud_.num_sh_coefficients() - 1);
  for (int k = 0; k < rest; ++k) cloud_.sh.push_back(float(style_.sh_rest_sigma * random.Normal(kShRest + k)));
  surface_of_.push_back(static_cast<std::uint16_t>(surface));
}

void DiscCloudBuilder::AddRectangle(int surface, const Eigen::Vector3d& origin, const Eigen::Vector3d& axis_u,
                                    const Eigen::Vector3d& axis_v, double extent_u, double extent_v,
                                    const SurfaceTexture& texture, const SurfaceMask& mask) {
  const int nu = CellCount(extent_u, spacing_), nv = CellCount(extent_v, spacing_);
  const double step_u = extent_u / nu, step_v = extent_v / nv;
  SurfacePoint point;
  point.normal = axis_u.cross(axis_v).normalized();
  point.tangent_u = axis_u;
  point.tangent_v = axis_v;
  for (int j = 0; j < nv; ++j) {
    for (int i = 0; i < nu; ++i) {
      // Jittered grid: regular enough to cover, irregular enough to avoid
      // moire against the pixel grid.
      const CounterRandom random = disc_random_.Key({surface, i, j});
      point.u = (i + 0.5 + random.Uniform(kJitterU, -0.25, 0.25)) * step_u;
      point.v = (j + 0.5 + random.Uniform(kJitterV, -0.25, 0.25)) * step_v;
      point.position = origin + point.u * axis_u + point.v * axis_v;
      if (mask && !mask(point.position)) continue;
      AddDisc(surface, point, i, j, texture);
    }
  }
}

void DiscCloudBuilder::AddCylinderSide(int surface, const Eigen::Vector3d& base_centre, double radius, double height,
                                       const SurfaceTexture& texture) {
  const int n_around = std::max(6, CellCount(2.0 * kPi * radius, spacing_));
  const int n_up = CellCount(height, spacing_);
  SurfacePoint point;
  for (int j = 0; j < n_up; ++j) {
    for (int i = 0; i < n_around; ++i) {
      const CounterRandom random = disc_random_.Key({surface, i, j});
      const double angle = (i + 0.5 + random.Uniform(kJitterU, -0.25, 0.25)) * 2.0 * kPi / n_around;
      const double z = (j + 0.5 + random.Uniform(kJitterV, -0.25, 0.25)) * height / n_up;
      point.normal = Eigen::Vector3d(std::cos(angle), std::sin(angle), 0.0);
      point.tangent_u = Eigen::Vector3d(-std::sin(angle), std::cos(angle), 0.0);
      point.tangent_v = Eigen::Vector3d::UnitZ();
      point.position = base_centre + radius * point.normal + z * Eigen::Vector3d::UnitZ();
      point.u = angle * radius;
      point.v = z;
      AddDisc(surface, point, i, j, texture);
    }
  }
}

void DiscCloudBuilder::AddHorizontalCircle(int surface, const Eigen::Vector3d& centre, double radius, bool facing_up,
                                           const SurfaceTexture& texture) {
  const int n_rings = CellCount(radius, spacing_);
  const double ring_step = radius / n_rings;
  SurfacePoint point;
  point.normal = Eigen::Vector3d(0.0, 0.0, facing_up ? 1.0 : -1.0);
  for (int ring = 0; ring < n_rings; ++ring) {
    const double ring_radius = (ring + 0.5) * ring_step;
    const int n_around = std::max(1, static_cast<int>(std::lround(2.0 * kPi * ring_radius / spacing_)));
    for (int i = 0; i < n_around; ++i) {
      const CounterRandom random = disc_random_.Key({surface, ring, i});
      const double angle = (i + 0.5 + random.Uniform(kJitterU, -0.25, 0.25)) * 2.0 * kPi / n_around;
      const double r = ring_radius + random.Uniform(kJitterV, -0.2, 0.2) * ring_step;
      point.position = centre + Eigen::Vector3d(r * std::cos(angle), r * std::sin(angle), 0.0);
      point.tangent_u = Eigen::Vector3d::UnitX();
      point.tangent_v = point.normal.cross(point.tangent_u);
      point.u = point.position.x() - centre.x();
      point.v = point.position.y() - centre.y();
      AddDisc(surface, point, ring, i, texture);
    }
  }
}

void DiscCloudBuilder::AddSphere(int surface, const Eigen::Vector3d& centre, double radius, double min_latitude,
                                 const SurfaceTexture& texture) {
  const int n_lat = std::max(3, CellCount(kPi * radius, spacing_));
  SurfacePoint point;
  for (int ring = 0; ring < n_lat; ++ring) {
    const double latitude = -0.5 * kPi + (ring + 0.5) * kPi / n_lat;
    if (latitude < min_latitude) continue;
    const int n_around =
        std::max(3, static_cast<int>(std::lround(2.0 * kPi * radius * std::cos(latitude) / spacing_)));
    for (int i = 0; i < n_around; ++i) {
      const CounterRandom random = disc_random_.Key({surface, ring, i});
      const double longitude = (i + 0.5 + random.Uniform(kJitterU, -0.25, 0.25)) * 2.0 * kPi / n_around;
      const double cl = std::cos(latitude), sl = std::sin(latitude);
      const double co = std::cos(longitude), so = std::sin(longitude);
      point.normal = Eigen::Vector3d(cl * co, cl * so, sl);
      point.tangent_u = Eigen::Vector3d(-so, co, 0.0);       // east
      point.tangent_v = Eigen::Vector3d(-sl * co, -sl * so, cl);  // north
      point.position = centre + radius * point.normal;
      point.u = longitude * radius;
      point.v = latitude * radius;
      AddDisc(surface, point, ring, i, texture);
    }
  }
}

GaussianCloud DiscCloudBuilder::TakeCloud() {
  GaussianCloud out = std::move(cloud_);
  cloud_ = GaussianCloud();
  cloud_.sh_degree = out.sh_degree;
  return out;
}

}  // namespace ugs
