// Pinhole camera with OpenCV distortion (radial-tangential with the rational
// terms, or fisheye).
//
// Pixel-centre convention (used everywhere in the project): the centre of the
// pixel in column i, row j lies at continuous image coordinates (u, v) = (i, j);
// the image spans [-0.5, W - 0.5] x [-0.5, H - 0.5]. This is OpenCV's
// convention; a point x_cam projects to u = fx * x / z + cx. COLMAP and
// instant-ngp put pixel centres at i + 0.5: their readers subtract 0.5 from
// cx, cy on input and add it on output (see docs/conventions.md).
#pragma once

#include <Eigen/Core>
#include <string>

namespace ugs {

// Caps on a camera's (and so an image's) size, checked by
// PinholeCamera::Validate and so by every reader that makes a camera
// (CAMERA.json, Q.json, transforms.json, COLMAP): a size a file claims is
// refused above them rather than sizing an image or a render buffer.
inline constexpr int kMaxImageSide = 65536;                     // width and height, pixels
inline constexpr long long kMaxImagePixels = 1LL << 28;         // width * height (1 GiB of float RGBA)

// The two distortion models OpenCV implements.
enum class DistortionModel {
  // OpenCV's radial-tangential model with its rational terms (cv::projectPoints,
  // distCoeffs (k1, k2, p1, p2, k3, k4, k5, k6)): for a normalised point with
  // r2 = x^2 + y^2,
  //   radial = (1 + k1 r2 + k2 r2^2 + k3 r2^3) / (1 + k4 r2 + k5 r2^2 + k6 r2^3)
  //   x' = x radial + 2 p1 x y + p2 (r2 + 2 x^2), y' likewise.
  // COLMAP's SIMPLE_RADIAL, RADIAL, OPENCV and FULL_OPENCV.
  kRadialTangential,
  // The Kannala-Brandt equidistant fisheye model (cv::fisheye, COLMAP's
  // OPENCV_FISHEYE): theta = atan(r), theta_d = theta (1 + k1 theta^2 +
  // k2 theta^4 + k3 theta^6 + k4 theta^8), (x', y') = (theta_d / r) (x, y).
  // Uses k1..k4 only; p1, p2, k5, k6 must be 0. Even with every coefficient
  // 0 it is a distortion (the equidistant projection, not a pinhole).
  kFisheye,
};

// Lens distortion. The member order keeps {k1, k2, p1, p2, k3} initialisers
// (the original 5-coefficient form) meaning what they did.
struct Distortion {
  double k1 = 0, k2 = 0, p1 = 0, p2 = 0, k3 = 0;
  double k4 = 0, k5 = 0, k6 = 0;  // rational terms (radial-tangential) or k4 (fisheye)
  DistortionModel model = DistortionModel::kRadialTangential;

  // No distortion: radial-tangential with every coefficient 0.
  bool IsZero() const {
    return model == DistortionModel::kRadialTangential && k1 == 0 && k2 == 0 && p1 == 0 && p2 == 0 && k3 == 0 &&
           k4 == 0 && k5 == 0 && k6 == 0;
  }
  // Radial-tangential with a non-zero k4, k5 or k6.
  bool IsRational() const {
    return model == DistortionModel::kRadialTangential && (k4 != 0 || k5 != 0 || k6 != 0);
  }
  bool IsFisheye() const { return model == DistortionModel::kFisheye; }
  bool operator==(const Distortion&) const = default;
};

// "radial-tangential" or "fisheye" (for messages).
const char* DistortionModelName(DistortionModel model);

struct PinholeCamera {
  int width = 0;
  int height = 0;
  double fx = 0, fy = 0, cx = 0, cy = 0;
  Distortion distortion;

  // Empty when sizes are positive and within kMaxImageSide and
  // kMaxImagePixels, focal lengths are positive, everything is finite and a
  // fisheye distortion has p1 = p2 = k5 = k6 = 0; otherwise a sentence naming
  // the field and value.
  std::string Validate() const;

  Eigen::Matrix3d K() const;

  // Camera point -> distorted pixel (z must be > 0).
  Eigen::Vector2d Project(const Eigen::Vector3d& point_in_cam) const;
  // Distorted pixel -> normalised undistorted image point (x/z, y/z);
  // iterative inverse of the distortion model.
  Eigen::Vector2d Unproject(const Eigen::Vector2d& pixel) const;

  // Distortion applied to / removed from normalised image points.
  Eigen::Vector2d Distort(const Eigen::Vector2d& normalized) const;
  Eigen::Vector2d Undistort(const Eigen::Vector2d& distorted_normalized) const;

  // The same camera without distortion (the one the renderer uses after an
  // image has been undistorted).
  PinholeCamera WithoutDistortion() const;

  // The camera resampled to new_width x round(height * new_width / width),
  // keeping the field of view and the pixel-centre convention:
  // c' = (c + 0.5) * s - 0.5.
  PinholeCamera Scaled(int new_width) const;
};

}  // namespace ugs
