#include "ugs/render/splat_math.h"

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <cmath>

#include "ugs/render/projection.h"
#include "ugs/render/spherical_harmonics.h"

namespace ugs {
namespace {

TEST(SplatMath, ExpNonPositiveMatchesStdExp) {
  double worst = 0.0;
  for (int i = 0; i <= 870000; ++i) {
    const float x = -static_cast<float>(i) * 1e-4f;
    const double exact = std::exp(static_cast<double>(x));
    worst = std::max(worst, std::abs(ExpNonPositive(x) - exact) / exact);
  }
  EXPECT_LT(worst, 3e-7);
  EXPECT_EQ(ExpNonPositive(-100.f), 0.f);
  EXPECT_EQ(ExpNonPositive(0.f), 1.f);
}

TEST(SplatMath, AlphaIsCappedAndZeroForPositivePower) {
  EXPECT_FLOAT_EQ(GaussianAlpha(1.0f, 0.0f), kMaxAlpha);
  EXPECT_EQ(GaussianAlpha(0.5f, 0.1f), 0.0f);
  EXPECT_NEAR(GaussianAlpha(0.5f, -1.0f), 0.5 * std::exp(-1.0), 1e-7);
}

// The EWA covariance, computed independently in double with Eigen.
TEST(Projection, Covariance2dMatchesIndependentEwa) {
  PinholeCamera camera;
  camera.width = 640;
  camera.height = 480;
  camera.fx = 525;
  camera.fy = 530;
  camera.cx = 319.5;
  camera.cy = 239.5;
  const Rigid3d cam_from_world(Eigen::Quaterniond(Eigen::AngleAxisd(0.4, Eigen::Vector3d(1, 2, 3).normalized())),
                               Eigen::Vector3d(0.3, -0.1, 2.0));
  GaussianCloud cloud;
  cloud.resize(1);
  cloud.means = {0.2f, -0.3f, 0.5f};
  cloud.log_scales = {std::log(0.05f), std::log(0.02f), std::log(0.003f)};
  cloud.rotations = {0.8f, 0.1f, -0.4f, 0.3f};
  cloud.opacity_logits[0] = 0.0f;
  const ProjectionCamera pc = MakeProjectionCamera(camera, cam_from_world, 0.01);
  ProjectedGaussian p;
  ASSERT_TRUE(ProjectGaussian(cloud, 0, pc, RenderOptions{}, &p));

  const Eigen::Vector3d mean(0.2, -0.3, 0.5);
  const Eigen::Vector3d p_cam = cam_from_world * mean;
  Eigen::Quaterniond q(0.8, 0.1, -0.4, 0.3);
  q.normalize();
  const Eigen::Matrix3d rs = q.toRotationMatrix() * Eigen::Vector3d(0.05, 0.02, 0.003).asDiagonal();
  const Eigen::Matrix3d sigma = rs * rs.transpose();
  Eigen::Matrix<double, 2, 3> j;
  j << camera.fx / p_cam.z(), 0, -camera.fx * p_cam.x() / (p_cam.z() * p_cam.z()), 0, camera.fy / p_cam.z(),
      -camera.fy * p_cam.y() / (p_cam.z() * p_cam.z());
  const Eigen::Matrix3d w = cam_from_world.rotation.toRotationMatrix();
  Eigen::Matrix2d cov = j * w * sigma * w.transpose() * j.transpose();
  cov.diagonal().array() += 0.3;
  EXPECT_NEAR(p.cov_a, cov(0, 0), 1e-4 * cov(0, 0));
  EXPECT_NEAR(p.cov_b, cov(0, 1), 1e-4 * cov(0, 0));
  EXPECT_NEAR(p.cov_c, cov(1, 1), 1e-4 * cov(1, 1));
  EXPECT_NEAR(p.mean_x, camera.fx * p_cam.x() / p_cam.z() + camera.cx, 1e-3);
  EXPECT_NEAR(p.mean_y, camera.fy * p_cam.y() / p_cam.z() + camera.cy, 1e-3);
  EXPECT_NEAR(p.depth, p_cam.z(), 1e-6);
  const Eigen::Matrix2d conic = cov.inverse();
  EXPECT_NEAR(p.conic_a, conic(0, 0), 1e-4 * conic(0, 0));
  EXPECT_NEAR(p.conic_b, conic(0, 1), 1e-4 * std::abs(conic(0, 0)));
  EXPECT_NEAR(p.conic_c, conic(1, 1), 1e-4 * conic(1, 1));
  const double lambda_max = cov.selfadjointView<Eigen::Lower>().eigenvalues().maxCoeff();
  EXPECT_EQ(p.radius, std::ceil(3.0 * std::sqrt(lambda_max)));
}

TEST(SphericalHarmonics, DegreeZeroAndOneFollowThe3dgsBasis) {
  const float dir[3] = {0.6f, 0.0f, 0.8f};
  float coeffs[12] = {1.0f, -2.0f, 0.0f, 0.5f, 0.0f, 0.0f, 0.0f, 0.5f, 0.0f, 0.0f, 0.0f, 0.5f};
  float rgb[3];
  EvaluateShColour(coeffs, 0, dir, rgb);
  EXPECT_NEAR(rgb[0], 0.5 + 0.28209479177387814, 1e-6);
  EXPECT_EQ(rgb[1], 0.0f);  // clamped at zero
  EvaluateShColour(coeffs, 1, dir, rgb);
  const double c1 = 0.4886025119029199;
  // Y1 = -c1 y, Y2 = c1 z, Y3 = -c1 x.
  EXPECT_NEAR(rgb[0], 0.5 + 0.28209479177387814 + 0.5 * (-c1 * 0.0), 1e-6);
  EXPECT_NEAR(rgb[1], std::max(0.0, 0.5 - 2 * 0.28209479177387814 + 0.5 * c1 * 0.8), 1e-6);
  EXPECT_NEAR(rgb[2], 0.5 + 0.5 * (-c1 * 0.6), 1e-6);
}

}  // namespace
}  // namespace ugs
