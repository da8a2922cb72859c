// The rational radial-tangential (OpenCV's 8 coefficients) and fisheye
// (cv::fisheye) distortion models against OpenCV itself.
#include <gtest/gtest.h>

#include <Eigen/Core>
#include <cmath>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <random>
#include <vector>

#include "ugs/formats/camera.h"
#include "ugs/formats/image.h"

namespace ugs {
namespace {

// Strong barrel distortion with the rational terms in use.
PinholeCamera RationalCamera() {
  PinholeCamera camera;
  camera.width = 640;
  camera.height = 480;
  camera.fx = 420;
  camera.fy = 415;
  camera.cx = 321.3;
  camera.cy = 238.6;
  camera.distortion = {0.9, -0.05, 0.0012, -0.0009, 0.02, 1.2, 0.15, 0.01};
  return camera;
}

// A wide-angle fisheye (cv::fisheye's model), about 190 degrees across the
// image diagonal.
PinholeCamera FisheyeCamera() {
  PinholeCamera camera;
  camera.width = 640;
  camera.height = 480;
  camera.fx = 210;
  camera.fy = 209;
  camera.cx = 318.7;
  camera.cy = 241.2;
  camera.distortion.model = DistortionModel::kFisheye;
  camera.distortion.k1 = 0.03;
  camera.distortion.k2 = -0.01;
  camera.distortion.k3 = 0.004;
  camera.distortion.k4 = -0.0008;
  return camera;
}

cv::Matx33d KOf(const PinholeCamera& c) { return {c.fx, 0, c.cx, 0, c.fy, c.cy, 0, 0, 1}; }
cv::Vec<double, 8> CoefficientsOf(const Distortion& d) { return {d.k1, d.k2, d.p1, d.p2, d.k3, d.k4, d.k5, d.k6}; }
cv::Vec4d FisheyeCoefficientsOf(const Distortion& d) { return {d.k1, d.k2, d.k3, d.k4}; }

// Random camera points in front of the camera within about `half_angle` of
// the axis.
std::vector<cv::Point3d> RandomPoints(double half_angle, int count) {
  std::mt19937 random(7);
  std::uniform_real_distribution<double> angle(0, half_angle), azimuth(-M_PI, M_PI), depth(0.5, 20);
  std::vector<cv::Point3d> points;
  for (int i = 0; i < count; ++i) {
    const double a = angle(random), b = azimuth(random), z = depth(random);
    points.emplace_back(z * std::tan(a) * std::cos(b), z * std::tan(a) * std::sin(b), z);
  }
  return points;
}

TEST(DistortionModelsTest, IsZeroMeansNoDistortion) {
  Distortion d;
  EXPECT_TRUE(d.IsZero());
  d.k5 = 1e-9;
  EXPECT_FALSE(d.IsZero());
  EXPECT_TRUE(d.IsRational());
  Distortion fisheye;
  fisheye.model = DistortionModel::kFisheye;
  EXPECT_FALSE(fisheye.IsZero());  // the equidistant projection is not a pinhole
  EXPECT_FALSE(fisheye.IsRational());
  PinholeCamera camera = FisheyeCamera();
  EXPECT_TRUE(camera.WithoutDistortion().distortion.IsZero());
  EXPECT_EQ(camera.Validate(), "");
  camera.distortion.p1 = 0.001;
  EXPECT_EQ(camera.Validate(), "p1 is 0.001 (the fisheye model has k1..k4 only; must be 0)");
  camera = RationalCamera();
  EXPECT_EQ(camera.Validate(), "");
  camera.distortion.k6 = NAN;
  EXPECT_EQ(camera.Validate(), "k6 is nan (must be finite)");
}

TEST(DistortionModelsTest, RationalProjectionMatchesOpenCv) {
  const PinholeCamera camera = RationalCamera();
  const std::vector<cv::Point3d> points = RandomPoints(0.7, 200);
  std::vector<cv::Point2d> expected;
  cv::projectPoints(points, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), KOf(camera), CoefficientsOf(camera.distortion),
                    expected);
  for (std::size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector2d pixel = camera.Project({points[i].x, points[i].y, points[i].z});
    EXPECT_NEAR(pixel.x(), expected[i].x, 1e-9) << i;
    EXPECT_NEAR(pixel.y(), expected[i].y, 1e-9) << i;
  }
}

TEST(DistortionModelsTest, FisheyeProjectionMatchesOpenCv) {
  const PinholeCamera camera = FisheyeCamera();
  // Up to 85 degrees off the axis.
  std::vector<cv::Point3d> points = RandomPoints(85 * M_PI / 180, 200);
  points.emplace_back(0, 0, 3);  // on the axis
  points.emplace_back(1e-12, -2e-12, 1);
  std::vector<cv::Point2d> expected;
  cv::fisheye::projectPoints(points, expected, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), KOf(camera),
                             FisheyeCoefficientsOf(camera.distortion));
  for (std::size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector2d pixel = camera.Project({points[i].x, points[i].y, points[i].z});
    EXPECT_NEAR(pixel.x(), expected[i].x, 1e-9) << i;
    EXPECT_NEAR(pixel.y(), expected[i].y, 1e-9) << i;
  }
}

// Undistort(Distort(x)) == x for points across the whole image (and beyond
// its corners for the fisheye).
TEST(DistortionModelsTest, UndistortInvertsDistort) {
  for (const PinholeCamera& camera : {RationalCamera(), FisheyeCamera()}) {
    SCOPED_TRACE(DistortionModelName(camera.distortion.model));
    const double half_angle = camera.distortion.IsFisheye() ? 89.5 * M_PI / 180 : 0.75;
    for (const cv::Point3d& p : RandomPoints(half_angle, 500)) {
      const Eigen::Vector2d x(p.x / p.z, p.y / p.z);
      const Eigen::Vector2d back = camera.Undistort(camera.Distort(x));
      EXPECT_LT((back - x).norm(), 1e-10 * std::max(1.0, x.norm())) << x.transpose();
    }
  }
}

// Unproject against cv::undistortPoints / cv::fisheye::undistortPoints on the
// pixels of a grid over the image, and Project(Unproject(pixel)) == pixel.
TEST(DistortionModelsTest, UnprojectMatchesOpenCv) {
  for (const PinholeCamera& camera : {RationalCamera(), FisheyeCamera()}) {
    SCOPED_TRACE(DistortionModelName(camera.distortion.model));
    const bool fisheye = camera.distortion.IsFisheye();
    std::vector<cv::Point2d> pixels, expected;
    for (int y = 20; y < camera.height; y += 40) {
      for (int x = 20; x < camera.width; x += 40) pixels.emplace_back(x, y);
    }
    const cv::TermCriteria criteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 1000, 1e-14);
    if (fisheye) {
      cv::fisheye::undistortPoints(pixels, expected, KOf(camera), FisheyeCoefficientsOf(camera.distortion),
                                   cv::noArray(), cv::noArray(), criteria);
    } else {
      cv::undistortPoints(pixels, expected, KOf(camera), CoefficientsOf(camera.distortion), cv::noArray(),
                          cv::noArray(), criteria);
    }
    // theta_d at 90 degrees off the axis (1.639 for this camera).
    const Distortion& d = camera.distortion;
    const double t2 = M_PI * M_PI / 4;
    const double max_theta_d = M_PI / 2 * (1 + t2 * (d.k1 + t2 * (d.k2 + t2 * (d.k3 + t2 * d.k4))));
    int compared = 0, beyond_half_pi = 0, beyond_ninety_degrees = 0;
    for (std::size_t i = 0; i < pixels.size(); ++i) {
      const Eigen::Vector2d distorted((pixels[i].x - camera.cx) / camera.fx, (pixels[i].y - camera.cy) / camera.fy);
      const double theta_d = distorted.norm();
      const Eigen::Vector2d n = camera.Unproject({pixels[i].x, pixels[i].y});
      // cv::fisheye clamps theta_d to pi / 2.
      if (!fisheye || theta_d < M_PI / 2 - 1e-3) {
        EXPECT_NEAR(n.x(), expected[i].x, 1e-7 * std::max(1.0, n.norm())) << pixels[i];
        EXPECT_NEAR(n.y(), expected[i].y, 1e-7 * std::max(1.0, n.norm())) << pixels[i];
        ++compared;
      } else if (theta_d < max_theta_d - 1e-3) {
        ++beyond_half_pi;
      } else {
        if (theta_d > max_theta_d) {
          EXPECT_GT(n.norm(), 1e5);  // more than 90 degrees off the axis: far out in its direction
          EXPECT_GT(n.dot(distorted), 0);
          ++beyond_ninety_degrees;
        }
        continue;
      }
      const Eigen::Vector2d pixel = camera.Project({n.x(), n.y(), 1});
      EXPECT_NEAR(pixel.x(), pixels[i].x, 1e-8) << pixels[i];
      EXPECT_NEAR(pixel.y(), pixels[i].y, 1e-8) << pixels[i];
    }
    EXPECT_GT(compared, int(pixels.size()) / 2);
    if (fisheye) {
      EXPECT_GT(beyond_half_pi, 0);
      EXPECT_GT(beyond_ninety_degrees, 0);
    }
  }
}

// A smooth checkerboard (0..1, period 24 px) in undistorted pixels.
float Checker(double u, double v) {
  return float(0.5 + 0.5 * std::sin(2 * M_PI * u / 24) * std::sin(2 * M_PI * v / 24));
}

// A synthetic distorted photo of the checkerboard, undistorted by
// UndistortImage and by OpenCV (cv::undistort / cv::fisheye::undistortImage,
// new K = K): the two agree wherever the source lies inside the photo, and
// both are the straight board.
TEST(DistortionModelsTest, UndistortImageMatchesOpenCv) {
  for (const PinholeCamera& camera : {RationalCamera(), FisheyeCamera()}) {
    SCOPED_TRACE(DistortionModelName(camera.distortion.model));
    Image distorted(camera.width, camera.height, 1);
    for (int y = 0; y < camera.height; ++y) {
      for (int x = 0; x < camera.width; ++x) {
        const Eigen::Vector2d n = camera.Unproject({x, y});
        distorted.at(x, y, 0) = Checker(camera.fx * n.x() + camera.cx, camera.fy * n.y() + camera.cy);
      }
    }
    const Image ours = UndistortImage(distorted, camera);
    const cv::Mat input(camera.height, camera.width, CV_32FC1, distorted.data.data());
    cv::Mat theirs;
    if (camera.distortion.IsFisheye()) {
      cv::fisheye::undistortImage(input, theirs, KOf(camera), FisheyeCoefficientsOf(camera.distortion), KOf(camera));
    } else {
      cv::undistort(input, theirs, KOf(camera), CoefficientsOf(camera.distortion));
    }
    ASSERT_EQ(theirs.type(), CV_32FC1);
    double difference = 0, max_difference = 0, error = 0;
    int count = 0;
    for (int y = 0; y < camera.height; ++y) {
      for (int x = 0; x < camera.width; ++x) {
        const Eigen::Vector2d source =
            camera.Project({(x - camera.cx) / camera.fx, (y - camera.cy) / camera.fy, 1});
        if (!(source.x() >= 1 && source.x() <= camera.width - 2 && source.y() >= 1 &&
              source.y() <= camera.height - 2)) {
          continue;
        }
        const double d = std::abs(ours.at(x, y, 0) - theirs.at<float>(y, x));
        difference += d;
        max_difference = std::max(max_difference, d);
        error += std::abs(ours.at(x, y, 0) - Checker(x, y));
        ++count;
      }
    }
    ASSERT_GT(count, camera.width * camera.height / 3);
    // OpenCV's remap quantises the sample position to 1/32 pixel.
    EXPECT_LT(difference / count, 2e-3);
    EXPECT_LT(max_difference, 0.03);
    EXPECT_LT(error / count, 0.01);  // bilinear sampling of the smooth board
  }
}

}  // namespace
}  // namespace ugs
