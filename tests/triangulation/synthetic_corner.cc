#include "synthetic_corner.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdint>

#include "ugs/formats/gaussians.h"
#include "ugs/render/rasterizer.h"

namespace ugs::test {
namespace {

constexpr double kHalf = 1.0;         // floor [-1, 1]^2 at z = 0
constexpr double kWallHeight = 1.5;   // back wall y = 1, left wall x = -1
const Eigen::Vector3d kBallCentre(0.2, 0.1, 0.35);
constexpr double kBallRadius = 0.35;
constexpr double kSpacing = 0.012;    // between disc centres

std::uint64_t Mix(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ull;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
  return x ^ (x >> 31);
}

double Lattice(std::uint64_t seed, std::int64_t i, std::int64_t j) {
  return double(Mix(seed ^ Mix(std::uint64_t(i) * 0x100000001b3ull ^ Mix(std::uint64_t(j)))) >> 11) * 0x1.0p-53;
}

double ValueNoise(std::uint64_t seed, double x, double y) {
  const double fx = std::floor(x), fy = std::floor(y);
  const double tx = x - fx, ty = y - fy;
  const double sx = tx * tx * (3 - 2 * tx), sy = ty * ty * (3 - 2 * ty);
  const auto i = std::int64_t(fx), j = std::int64_t(fy);
  const double a = Lattice(seed, i, j), b = Lattice(seed, i + 1, j);
  const double c = Lattice(seed, i, j + 1), d = Lattice(seed, i + 1, j + 1);
  return (a + (b - a) * sx) * (1 - sy) + (c + (d - c) * sx) * sy;
}

// Blobs from 12 cm down to 3 cm: texture SIFT finds at every scale.
Eigen::Vector3d Albedo(int surface, double u, double v) {
  Eigen::Vector3d rgb;
  for (int c = 0; c < 3; ++c) {
    double sum = 0, weight = 0, amplitude = 1;
    for (int octave = 0; octave < 3; ++octave) {
      const double cell = 0.12 / (1 << octave);
      sum += amplitude * ValueNoise(std::uint64_t(97 * surface + 13 * c + octave), u / cell, v / cell);
      weight += amplitude;
      amplitude *= 0.7;
    }
    rgb[c] = std::clamp(0.5 + 1.6 * (sum / weight - 0.5), 0.02, 0.98);
  }
  return rgb;
}

struct SurfaceHit {
  int surface;
  double u, v, distance;
};

SurfaceHit Nearest(const Eigen::Vector3d& p) {
  auto clamp = [](double x, double lo, double hi) { return std::clamp(x, lo, hi); };
  SurfaceHit best{-1, 0, 0, 1e30};
  auto consider = [&](int s, const Eigen::Vector3d& q, double u, double v) {
    const double d = (p - q).norm();
    if (d < best.distance) best = {s, u, v, d};
  };
  {  // floor
    const Eigen::Vector3d q(clamp(p.x(), -kHalf, kHalf), clamp(p.y(), -kHalf, kHalf), 0);
    consider(0, q, q.x(), q.y());
  }
  {  // back wall
    const Eigen::Vector3d q(clamp(p.x(), -kHalf, kHalf), kHalf, clamp(p.z(), 0, kWallHeight));
    consider(1, q, q.x(), q.z());
  }
  {  // left wall
    const Eigen::Vector3d q(-kHalf, clamp(p.y(), -kHalf, kHalf), clamp(p.z(), 0, kWallHeight));
    consider(2, q, q.y(), q.z());
  }
  {  // ball: texture on (longitude, latitude) scaled to metres
    const Eigen::Vector3d d = p - kBallCentre;
    const Eigen::Vector3d n = d.norm() > 0 ? Eigen::Vector3d(d.normalized()) : Eigen::Vector3d::UnitZ();
    const Eigen::Vector3d q = kBallCentre + kBallRadius * n;
    consider(3, q, kBallRadius * std::atan2(n.y(), n.x()), kBallRadius * std::asin(std::clamp(n.z(), -1.0, 1.0)));
  }
  return best;
}

void AddDisc(GaussianCloud* cloud, const Eigen::Vector3d& position, const Eigen::Vector3d& tu,
             const Eigen::Vector3d& tv, const Eigen::Vector3d& colour) {
  const std::size_t i = cloud->size();
  cloud->means.insert(cloud->means.end(), {float(position.x()), float(position.y()), float(position.z())});
  const float tangent = std::log(float(0.6 * kSpacing));
  cloud->log_scales.insert(cloud->log_scales.end(), {tangent, tangent, std::log(0.0008f)});
  Eigen::Matrix3d axes;
  axes.col(0) = tu.normalized();
  axes.col(1) = tv.normalized();
  axes.col(2) = tu.cross(tv).normalized();
  const Eigen::Quaterniond q(axes);
  cloud->rotations.insert(cloud->rotations.end(), {float(q.w()), float(q.x()), float(q.y()), float(q.z())});
  cloud->opacity_logits.push_back(std::log(0.97f / 0.03f));
  for (int c = 0; c < 3; ++c) cloud->sh.push_back(float((colour[c] - 0.5) / kShC0));
  (void)i;
}

GaussianCloud BuildCloud() {
  GaussianCloud cloud;
  cloud.sh_degree = 0;
  const int n_floor = int(2 * kHalf / kSpacing), n_up = int(kWallHeight / kSpacing);
  for (int a = 0; a < n_floor; ++a) {
    for (int b = 0; b < n_floor; ++b) {
      const double x = -kHalf + (a + 0.5) * kSpacing, y = -kHalf + (b + 0.5) * kSpacing;
      if ((Eigen::Vector2d(x, y) - kBallCentre.head<2>()).norm() < 0.6 * kBallRadius) continue;  // under the ball
      AddDisc(&cloud, {x, y, 0}, Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitY(), Albedo(0, x, y));
    }
  }
  for (int a = 0; a < n_floor; ++a) {
    for (int b = 0; b < n_up; ++b) {
      const double s = -kHalf + (a + 0.5) * kSpacing, z = (b + 0.5) * kSpacing;
      AddDisc(&cloud, {s, kHalf, z}, Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitZ(), Albedo(1, s, z));
      AddDisc(&cloud, {-kHalf, s, z}, Eigen::Vector3d::UnitY(), Eigen::Vector3d::UnitZ(), Albedo(2, s, z));
    }
  }
  const int n_lat = int(M_PI * kBallRadius / kSpacing);
  for (int a = 0; a < n_lat; ++a) {
    const double lat = -M_PI / 2 + (a + 0.5) * M_PI / n_lat;
    const int n_lon = std::max(1, int(2 * M_PI * kBallRadius * std::cos(lat) / kSpacing));
    for (int b = 0; b < n_lon; ++b) {
      const double lon = -M_PI + (b + 0.5) * 2 * M_PI / n_lon;
      const Eigen::Vector3d n(std::cos(lat) * std::cos(lon), std::cos(lat) * std::sin(lon), std::sin(lat));
      const Eigen::Vector3d east(-std::sin(lon), std::cos(lon), 0);
      AddDisc(&cloud, kBallCentre + kBallRadius * n, east, n.cross(east),
              Albedo(3, kBallRadius * lon, kBallRadius * lat));
    }
  }
  return cloud;
}

}  // namespace

const CornerScene& GetCornerScene() {
  static const CornerScene* scene = [] {
    auto* s = new CornerScene;
    s->camera.width = 320;
    s->camera.height = 240;
    s->camera.fx = s->camera.fy = 280;
    s->camera.cx = 159.5;
    s->camera.cy = 119.5;
    const GaussianCloud cloud = BuildCloud();
    const Eigen::Vector3d target(-0.2, 0.2, 0.45);
    Renderer renderer;
    RenderOptions options;
    options.background[0] = options.background[1] = options.background[2] = 0.5f;
    for (int k = 0; k < 12; ++k) {
      const double azimuth = (-80.0 + 60.0 * k / 11) * M_PI / 180;
      const Eigen::Vector3d eye = target + Eigen::Vector3d(2.4 * std::cos(azimuth), 2.4 * std::sin(azimuth),
                                                           0.9 + 0.1 * std::sin(1.7 * k));
      s->cam_from_world.push_back(CamFromWorldLookingAt(eye, target, Eigen::Vector3d::UnitZ()));
      RenderResult r;
      renderer.Render(cloud, s->camera, s->cam_from_world.back(), options, {}, &r);
      Image photo(r.width, r.height, 3);
      photo.data = r.rgb;
      s->photos.push_back(std::move(photo));
    }
    return s;
  }();
  return *scene;
}

double DistanceToCornerScene(const Eigen::Vector3d& p) { return Nearest(p).distance; }

Eigen::Vector3d CornerSceneColour(const Eigen::Vector3d& p) {
  const SurfaceHit hit = Nearest(p);
  return Albedo(hit.surface, hit.u, hit.v);
}

}  // namespace ugs::test
