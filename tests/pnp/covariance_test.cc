// The 6x6 covariance: its Jacobian against finite differences of the
// documented parameterisation, and its scale against the Monte Carlo spread of
// the estimator itself.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <random>
#include <vector>

#include "ugs/pnp/absolute_pose.h"
#include "ugs/pnp/refinement.h"
#include "ugs/fixtures/synthetic_pnp.h"

namespace ugs {
namespace {

using Matrix6d = Eigen::Matrix<double, 6, 6>;
using Vector6d = Eigen::Matrix<double, 6, 1>;

// (dw, dc) of estimate relative to truth: R_est = Exp(dw) R_true (dw in the
// camera frame), c_est = c_true + dc (world frame).
Vector6d PoseError(const Rigid3d& estimate, const Rigid3d& truth) {
  const Eigen::AngleAxisd aa(estimate.rotation * truth.rotation.conjugate());
  Vector6d e;
  e.head<3>() = aa.angle() * aa.axis();
  e.tail<3>() = CameraCentreInWorld(estimate) - CameraCentreInWorld(truth);
  return e;
}

Rigid3d Perturb(const Rigid3d& pose, const Vector6d& d) {
  const double angle = d.head<3>().norm();
  const Eigen::Quaterniond dq =
      angle > 0 ? Eigen::Quaterniond(Eigen::AngleAxisd(angle, d.head<3>() / angle)) : Eigen::Quaterniond::Identity();
  const Eigen::Quaterniond q = dq * pose.rotation;
  const Eigen::Vector3d centre = CameraCentreInWorld(pose) + d.tail<3>();
  return Rigid3d(q, -(q * centre));
}

TEST(PoseCovariance, MatchesSigmaSquaredTimesInverseOfNumericJtJ) {
  SyntheticPnpOptions po;
  po.num_points = 60;
  po.outlier_ratio = 0;
  po.seed = 21;
  const SyntheticPnpProblem p = MakeSyntheticPnpProblem(po);
  const auto& c = p.correspondences;
  const double sigma = 0.7;
  const PoseCovariance cov = EstimatePoseCovariance(p.camera, c.points2D, c.points3D_in_world, {}, RobustLoss::kTrivial,
                                                    1.0, p.cam_from_world, sigma);
  ASSERT_TRUE(cov.valid);
  EXPECT_DOUBLE_EQ(cov.sigma_px, sigma);
  // Numeric Jacobian of the pixel residuals w.r.t. (dw, dc).
  const int n = static_cast<int>(c.points2D.size());
  Eigen::MatrixXd j(2 * n, 6);
  auto residuals = [&](const Rigid3d& pose) {
    Eigen::VectorXd r(2 * n);
    for (int i = 0; i < n; ++i) {
      const Eigen::Vector3d x = pose * c.points3D_in_world[i];
      r(2 * i) = p.camera.fx * x.x() / x.z() + p.camera.cx - c.points2D[i].x();
      r(2 * i + 1) = p.camera.fy * x.y() / x.z() + p.camera.cy - c.points2D[i].y();
    }
    return r;
  };
  const double h = 1e-6;
  for (int k = 0; k < 6; ++k) {
    Vector6d d = Vector6d::Zero();
    d[k] = h;
    j.col(k) = (residuals(Perturb(p.cam_from_world, d)) - residuals(Perturb(p.cam_from_world, -d))) / (2 * h);
  }
  const Matrix6d expected = sigma * sigma * (j.transpose() * j).inverse();
  EXPECT_LT((cov.covariance - expected).norm(), 1e-5 * expected.norm());
}

TEST(PoseCovariance, WeightsGiveTheSandwich) {
  SyntheticPnpOptions po;
  po.num_points = 40;
  po.outlier_ratio = 0;
  po.seed = 22;
  const SyntheticPnpProblem p = MakeSyntheticPnpProblem(po);
  const auto& c = p.correspondences;
  // Uniform weights of any size give the unweighted covariance; unequal ones
  // give a larger one than their "inverse variance" reading would.
  const PoseCovariance flat = EstimatePoseCovariance(p.camera, c.points2D, c.points3D_in_world, {}, RobustLoss::kTrivial,
                                                     1.0, p.cam_from_world, 1.0);
  const PoseCovariance scaled = EstimatePoseCovariance(p.camera, c.points2D, c.points3D_in_world,
                                                       std::vector<double>(40, 0.3), RobustLoss::kTrivial, 1.0,
                                                       p.cam_from_world, 1.0);
  EXPECT_LT((flat.covariance - scaled.covariance).norm(), 1e-9 * flat.covariance.norm());
  std::vector<double> uneven(40, 1.0);
  for (int i = 0; i < 40; i += 2) uneven[i] = 0.1;
  const PoseCovariance sandwich = EstimatePoseCovariance(p.camera, c.points2D, c.points3D_in_world, uneven,
                                                         RobustLoss::kTrivial, 1.0, p.cam_from_world, 1.0);
  EXPECT_GT(sandwich.covariance.trace(), flat.covariance.trace());
  // Fewer than 4 points with weight: no covariance.
  std::vector<double> three(40, 0.0);
  three[0] = three[1] = three[2] = 1;
  EXPECT_FALSE(EstimatePoseCovariance(p.camera, c.points2D, c.points3D_in_world, three, RobustLoss::kTrivial, 1.0,
                                      p.cam_from_world, 1.0)
                   .valid);
}

// One scene, re-noised 200 times: the spread of the estimator's poses around
// the truth agrees with the covariance it reports (sigma estimated from the
// residuals each time).
TEST(PoseCovariance, AgreesWithTheMonteCarloSpread) {
  for (const double outliers : {0.0, 0.5}) {
    SyntheticPnpOptions po;
    po.num_points = 200;
    po.outlier_ratio = outliers;
    po.seed = 23;
    SyntheticPnpProblem p = MakeSyntheticPnpProblem(po);
    std::vector<Eigen::Vector2d> clean(p.correspondences.points2D.size());
    for (std::size_t i = 0; i < clean.size(); ++i) {
      const Eigen::Vector3d x = p.cam_from_world * p.correspondences.points3D_in_world[i];
      clean[i] = Eigen::Vector2d(p.camera.fx * x.x() / x.z() + p.camera.cx, p.camera.fy * x.y() / x.z() + p.camera.cy);
    }
    std::mt19937_64 rng(24);
    std::normal_distribution<double> normal;
    UpnpRansacOptions o;
    o.max_reprojection_error = 2.0;
    o.beta = 0;
    const int trials = 200;
    Matrix6d empirical = Matrix6d::Zero(), predicted = Matrix6d::Zero();
    double nees = 0;
    for (int t = 0; t < trials; ++t) {
      for (std::size_t i = 0; i < clean.size(); ++i)
        if (p.is_inlier[i]) p.correspondences.points2D[i] = clean[i] + Eigen::Vector2d(normal(rng), normal(rng));
      const AbsolutePoseResult r = EstimateAbsolutePoseUpnp(p.camera, p.correspondences, o);
      ASSERT_TRUE(r.success && r.covariance_valid) << r.failure_reason;
      const Vector6d e = PoseError(r.cam_from_world, p.cam_from_world);
      empirical += e * e.transpose() / trials;
      predicted += r.covariance / trials;
      nees += e.dot(r.covariance.ldlt().solve(e)) / trials;
      EXPECT_NEAR(r.noise_sigma_px, 1.0, 0.2);
    }
    // E[e^T C^-1 e] = 6 for a right covariance; 200 trials put the mean within
    // ~0.3 of it. Measured 6.5 (no outliers) and 6.9 (half outliers): the
    // reported covariance is ~10 % optimistic (the refinement set is chosen
    // from the same residuals). One off by 2x in scale gives 3 or 12.
    EXPECT_GT(nees, 4.5) << "outliers " << outliers;
    EXPECT_LT(nees, 8.0) << "outliers " << outliers;
    for (int k = 0; k < 6; ++k) {
      const double ratio = empirical(k, k) / predicted(k, k);
      EXPECT_GT(ratio, 0.6) << "parameter " << k << ", outliers " << outliers;
      EXPECT_LT(ratio, 1.6) << "parameter " << k << ", outliers " << outliers;
    }
  }
}

TEST(PoseCovariance, UntruncatedVarianceInvertsTheTruncatedMean) {
  for (const double sigma : {0.3, 1.0, 1.5}) {
    const double t = 2.0, a = t * t / (2 * sigma * sigma);
    const double truncated = 2 * sigma * sigma * (1 - a * std::exp(-a) / (1 - std::exp(-a)));
    EXPECT_NEAR(UntruncatedVariance(truncated, t), sigma * sigma, 1e-9 * sigma * sigma);
  }
  EXPECT_DOUBLE_EQ(UntruncatedVariance(2.0, 0.0), 1.0);  // no truncation: E|r|^2 = 2 sigma^2
  EXPECT_DOUBLE_EQ(UntruncatedVariance(0.0, 2.0), 0.0);
}

}  // namespace
}  // namespace ugs
