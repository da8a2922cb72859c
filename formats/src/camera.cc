#include "ugs/formats/camera.h"

#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <numbers>
#include <sstream>
#include <stdexcept>
#include <utility>

namespace ugs {
namespace {

std::string Text(double x) {
  std::ostringstream text;
  text.precision(10);
  text << x;
  return text.str();
}

// Radial-tangential distortion of a normalised point and its 2x2 Jacobian
// (OpenCV's model with the rational terms).
Eigen::Vector2d RadialTangential(const Distortion& d, const Eigen::Vector2d& n, Eigen::Matrix2d* jacobian) {
  const double x = n.x(), y = n.y();
  const double r2 = x * x + y * y;
  const double numerator = 1 + r2 * (d.k1 + r2 * (d.k2 + r2 * d.k3));
  const double denominator = 1 + r2 * (d.k4 + r2 * (d.k5 + r2 * d.k6));
  const double radial = numerator / denominator;
  const Eigen::Vector2d distorted(x * radial + 2 * d.p1 * x * y + d.p2 * (r2 + 2 * x * x),
                                  y * radial + d.p1 * (r2 + 2 * y * y) + 2 * d.p2 * x * y);
  if (jacobian != nullptr) {
    const double dnumerator_dr2 = d.k1 + r2 * (2 * d.k2 + 3 * r2 * d.k3);
    const double ddenominator_dr2 = d.k4 + r2 * (2 * d.k5 + 3 * r2 * d.k6);
    const double dradial_dr2 = (dnumerator_dr2 * denominator - numerator * ddenominator_dr2) /
                               (denominator * denominator);
    const double cross = 2 * x * y * dradial_dr2 + 2 * d.p1 * x + 2 * d.p2 * y;
    *jacobian << radial + 2 * x * x * dradial_dr2 + 2 * d.p1 * y + 6 * d.p2 * x, cross,  //
        cross, radial + 2 * y * y * dradial_dr2 + 6 * d.p1 * y + 2 * d.p2 * x;
  }
  return distorted;
}

// Fisheye (Kannala-Brandt, cv::fisheye) distortion of a normalised point:
// (x', y') = (theta_d(atan r) / r) (x, y).
Eigen::Vector2d Fisheye(const Distortion& d, const Eigen::Vector2d& n) {
  const double r = n.norm();
  // Below this theta_d / r = 1 + (k1 - 1/3) r^2 + ... is 1 in doubles.
  if (r < 1e-9) return n;
  const double theta = std::atan(r);
  const double t2 = theta * theta;
  const double theta_d = theta * (1 + t2 * (d.k1 + t2 * (d.k2 + t2 * (d.k3 + t2 * d.k4))));
  return (theta_d / r) * n;
}

// The inverse of Fisheye: theta from theta_d = |distorted| by Newton's
// method in one dimension (as cv::fisheye::undistortPoints, without its clamp
// of theta_d to pi / 2: a lens with k1 > 0 sees theta_d beyond pi / 2 within
// 90 degrees of its axis), then r = tan(theta). A pixel 90 degrees or more off
// the axis has no normalised point; it gets theta just below 90 degrees (a
// point about 1e6 out in its direction).
Eigen::Vector2d FisheyeInverse(const Distortion& d, const Eigen::Vector2d& distorted) {
  const double theta_d = distorted.norm();
  if (theta_d < 1e-9) return distorted;
  constexpr double kMaxTheta = std::numbers::pi / 2 - 1e-6;
  double theta = std::min(theta_d, kMaxTheta);
  for (int i = 0; i < 50; ++i) {
    const double t2 = theta * theta;
    const double f = theta * (1 + t2 * (d.k1 + t2 * (d.k2 + t2 * (d.k3 + t2 * d.k4)))) - theta_d;
    const double df = 1 + t2 * (3 * d.k1 + t2 * (5 * d.k2 + t2 * (7 * d.k3 + t2 * 9 * d.k4)));
    if (!(df > 0)) break;  // beyond the fold of the polynomial
    const double step = f / df;
    theta = std::clamp(theta - step, 0.0, kMaxTheta);
    if (std::abs(step) < 1e-16 * std::max(1.0, theta)) break;
  }
  return (std::tan(theta) / theta_d) * distorted;
}

}  // namespace

const char* DistortionModelName(DistortionModel model) {
  return model == DistortionModel::kFisheye ? "fisheye" : "radial-tangential";
}

std::string PinholeCamera::Validate() const {
  if (width <= 0) return "width is " + std::to_string(width) + " (must be positive)";
  if (height <= 0) return "height is " + std::to_string(height) + " (must be positive)";
  if (width > kMaxImageSide) {
    return "width is " + std::to_string(width) + " (at most " + std::to_string(kMaxImageSide) + ")";
  }
  if (height > kMaxImageSide) {
    return "height is " + std::to_string(height) + " (at most " + std::to_string(kMaxImageSide) + ")";
  }
  if (static_cast<long long>(width) * height > kMaxImagePixels) {
    return "size " + std::to_string(width) + "x" + std::to_string(height) + " has " +
           std::to_string(static_cast<long long>(width) * height) + " pixels (at most " +
           std::to_string(kMaxImagePixels) + ")";
  }
  const auto positive = [](const char* name, double v) -> std::string {
    if (std::isfinite(v) && v > 0) return "";
    return std::string(name) + " is " + Text(v) + " (must be positive and finite)";
  };
  const auto finite = [](const char* name, double v) -> std::string {
    if (std::isfinite(v)) return "";
    return std::string(name) + " is " + Text(v) + " (must be finite)";
  };
  for (const std::string& problem :
       {positive("fx", fx), positive("fy", fy), finite("cx", cx), finite("cy", cy),
        finite("k1", distortion.k1), finite("k2", distortion.k2), finite("p1", distortion.p1),
        finite("p2", distortion.p2), finite("k3", distortion.k3), finite("k4", distortion.k4),
        finite("k5", distortion.k5), finite("k6", distortion.k6)}) {
    if (!problem.empty()) return problem;
  }
  if (distortion.IsFisheye()) {
    for (const auto& [name, value] : {std::pair<const char*, double>{"p1", distortion.p1},
                                      {"p2", distortion.p2}, {"k5", distortion.k5}, {"k6", distortion.k6}}) {
      if (value != 0) {
        return std::string(name) + " is " + Text(value) + " (the fisheye model has k1..k4 only; must be 0)";
      }
    }
  }
  return "";
}

Eigen::Matrix3d PinholeCamera::K() const {
  Eigen::Matrix3d k;
  k << fx, 0, cx, 0, fy, cy, 0, 0, 1;
  return k;
}

Eigen::Vector2d PinholeCamera::Project(const Eigen::Vector3d& point_in_cam) const {
  if (!(point_in_cam.z() > 0)) {
    throw std::invalid_argument(
        "PinholeCamera::Project: point behind the camera (z = " + Text(point_in_cam.z()) + ")");
  }
  const Eigen::Vector2d d = Distort(point_in_cam.head<2>() / point_in_cam.z());
  return {fx * d.x() + cx, fy * d.y() + cy};
}

Eigen::Vector2d PinholeCamera::Unproject(const Eigen::Vector2d& pixel) const {
  return Undistort({(pixel.x() - cx) / fx, (pixel.y() - cy) / fy});
}

Eigen::Vector2d PinholeCamera::Distort(const Eigen::Vector2d& normalized) const {
  return distortion.IsFisheye() ? Fisheye(distortion, normalized) : RadialTangential(distortion, normalized, nullptr);
}

// Newton's method on Distort(x) = target, started at x = target (exact when
// there is no distortion). OpenCV's fixed-point iteration needs many more
// steps for strong distortion; Newton reaches 1e-15 in a handful. Halving a
// step that does not reduce the residual keeps it from overshooting near the
// edge of the image, where the radial polynomial flattens.
//
// The fisheye model is inverted along its radius (FisheyeInverse).
Eigen::Vector2d PinholeCamera::Undistort(const Eigen::Vector2d& distorted_normalized) const {
  if (distortion.IsZero()) return distorted_normalized;
  if (distortion.IsFisheye()) return FisheyeInverse(distortion, distorted_normalized);
  constexpr int kMaxIterations = 50;
  constexpr double kTolerance = 1e-15;
  Eigen::Vector2d x = distorted_normalized;
  Eigen::Matrix2d jacobian;
  Eigen::Vector2d residual = RadialTangential(distortion, x, &jacobian) - distorted_normalized;
  for (int i = 0; i < kMaxIterations && residual.norm() > kTolerance; ++i) {
    const Eigen::Vector2d step = jacobian.inverse() * residual;
    if (!step.allFinite()) break;
    double scale = 1;
    Eigen::Vector2d candidate, candidate_residual;
    Eigen::Matrix2d candidate_jacobian;
    do {
      candidate = x - scale * step;
      candidate_residual =
          RadialTangential(distortion, candidate, &candidate_jacobian) - distorted_normalized;
      scale /= 2;
    } while (candidate_residual.norm() >= residual.norm() && scale > 1e-6);
    // No step reduces the residual: x is as close as doubles allow, or the
    // point lies beyond the fold of the distortion and has no inverse.
    if (candidate_residual.norm() >= residual.norm()) break;
    x = candidate;
    residual = candidate_residual;
    jacobian = candidate_jacobian;
  }
  return x;
}

PinholeCamera PinholeCamera::WithoutDistortion() const {
  PinholeCamera camera = *this;
  camera.distortion = Distortion{};
  return camera;
}

// Pixel edges scale, not pixel centres: the image spans [-0.5, W - 0.5], so a
// coordinate u maps to (u + 0.5) * s - 0.5. The height is rounded, so y uses
// its own exact factor new_height / height (equal to s up to rounding): the
// resized image then covers exactly the same field of view in both axes.
PinholeCamera PinholeCamera::Scaled(int new_width) const {
  if (width <= 0 || height <= 0) {
    throw std::invalid_argument("PinholeCamera::Scaled: camera has no size (" +
                                std::to_string(width) + "x" + std::to_string(height) + ")");
  }
  if (new_width <= 0) {
    throw std::invalid_argument("PinholeCamera::Scaled: new width " + std::to_string(new_width) +
                                " must be positive");
  }
  const double sx = double(new_width) / width;
  const int new_height = std::max(1, int(std::lround(height * sx)));
  const double sy = double(new_height) / height;
  PinholeCamera camera = *this;
  camera.width = new_width;
  camera.height = new_height;
  camera.fx = fx * sx;
  camera.fy = fy * sy;
  camera.cx = (cx + 0.5) * sx - 0.5;
  camera.cy = (cy + 0.5) * sy - 0.5;
  return camera;
}

}  // namespace ugs
