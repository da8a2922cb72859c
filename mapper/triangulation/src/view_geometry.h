// A posed, undistorted pinhole view as the triangulator's phases use it.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <cstdint>

#include "ugs/formats/camera.h"
#include "ugs/formats/pose.h"

namespace ugs::triangulation_internal {

struct ViewGeometry {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();  // cam_from_world rotation
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();  // in the world
  double fx = 1, fy = 1, cx = 0, cy = 0;
  int width = 0, height = 0;

  ViewGeometry() = default;
  ViewGeometry(const PinholeCamera& camera, const Rigid3d& cam_from_world)
      : R(cam_from_world.rotation.normalized().toRotationMatrix()),
        t(cam_from_world.translation),
        centre(-R.transpose() * t),
        fx(camera.fx), fy(camera.fy), cx(camera.cx), cy(camera.cy),
        width(camera.width), height(camera.height) {}

  Eigen::Vector3d ToCamera(const Eigen::Vector3d& x_world) const { return R * x_world + t; }
  Eigen::Vector2d Project(const Eigen::Vector3d& x_cam) const {
    return {fx * x_cam.x() / x_cam.z() + cx, fy * x_cam.y() / x_cam.z() + cy};
  }
  // Pixel -> normalised image point (x / z, y / z).
  Eigen::Vector2d Normalise(const Eigen::Vector2d& pixel) const {
    return {(pixel.x() - cx) / fx, (pixel.y() - cy) / fy};
  }
  // Unit viewing ray of a pixel, in the world.
  Eigen::Vector3d Ray(const Eigen::Vector2d& pixel) const {
    const Eigen::Vector2d n = Normalise(pixel);
    return (R.transpose() * Eigen::Vector3d(n.x(), n.y(), 1.0)).normalized();
  }
  Eigen::Vector3d Axis() const { return R.row(2).transpose(); }  // optical axis in the world
  // The image spans [-0.5, W - 0.5] x [-0.5, H - 0.5] (camera.h).
  bool Inside(const Eigen::Vector2d& pixel) const {
    return pixel.x() >= -0.5 && pixel.y() >= -0.5 && pixel.x() <= width - 0.5 && pixel.y() <= height - 0.5;
  }
};

// Fundamental matrix of the pair: x_b^T F x_a = 0 for pixels (u, v, 1).
Eigen::Matrix3d FundamentalMatrix(const ViewGeometry& a, const ViewGeometry& b);

// Angle in degrees between two directions (any length).
inline double AngleBetweenDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b)) * 180.0 / M_PI;
}

// SplitMix64's finaliser, for the seeded choices.
inline std::uint64_t MixBits(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ull;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
  return x ^ (x >> 31);
}

}  // namespace ugs::triangulation_internal
