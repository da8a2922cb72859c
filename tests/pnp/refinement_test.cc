#include "ugs/pnp/refinement.h"

#include <gtest/gtest.h>

#include <stdexcept>

#include "ugs/fixtures/synthetic_pnp.h"

namespace ugs {
namespace {

Rigid3d Perturbed(const Rigid3d& pose, double degrees, const Eigen::Vector3d& shift) {
  const Eigen::Quaterniond dq(Eigen::AngleAxisd(degrees * M_PI / 180.0, Eigen::Vector3d(1, 2, 3).normalized()));
  return Rigid3d(dq * pose.rotation, pose.translation + shift);
}

TEST(RefineAbsolutePose, ConvergesToTheTruthOnExactData) {
  SyntheticPnpOptions po;
  po.num_points = 100;
  po.outlier_ratio = 0;
  po.noise_px = 0;
  po.seed = 31;
  const SyntheticPnpProblem p = MakeSyntheticPnpProblem(po);
  for (const RobustLoss loss : {RobustLoss::kTrivial, RobustLoss::kHuber, RobustLoss::kCauchy, RobustLoss::kTruncated}) {
    Rigid3d pose = Perturbed(p.cam_from_world, 2.0, Eigen::Vector3d(0.05, -0.03, 0.04));
    PoseRefinementOptions o;
    o.loss = loss;
    o.loss_scale = loss == RobustLoss::kTruncated ? 100.0 : 1.0;  // the start is ~20 px off
    const PoseRefinementSummary s =
        RefineAbsolutePose(p.camera, p.correspondences.points2D, p.correspondences.points3D_in_world, {}, o, &pose);
    EXPECT_TRUE(s.converged);
    EXPECT_LT(s.final_cost, 1e-12 + 1e-12 * s.initial_cost);
    EXPECT_LT(RotationErrorDegrees(pose, p.cam_from_world), 1e-8);
    EXPECT_LT(CentreError(pose, p.cam_from_world), 1e-12);  // exact data: measured 8e-16 m
  }
}

TEST(RefineAbsolutePose, RobustLossIgnoresOutliersAndWeightsSelect) {
  SyntheticPnpOptions po;
  po.num_points = 200;
  po.outlier_ratio = 0.3;
  po.seed = 32;
  const SyntheticPnpProblem p = MakeSyntheticPnpProblem(po);
  const auto& c = p.correspondences;
  PoseRefinementOptions o;
  o.loss = RobustLoss::kCauchy;
  o.loss_scale = 1.0;
  Rigid3d robust = Perturbed(p.cam_from_world, 0.3, Eigen::Vector3d(0.01, 0, 0));
  RefineAbsolutePose(p.camera, c.points2D, c.points3D_in_world, {}, o, &robust);
  EXPECT_LT(RotationErrorDegrees(robust, p.cam_from_world), 0.1);  // measured 0.028 deg
  // Weights 0 on the outliers: plain least squares on the inliers is accurate.
  std::vector<double> weights(c.points2D.size());
  for (std::size_t i = 0; i < weights.size(); ++i) weights[i] = p.is_inlier[i] ? 1.0 : 0.0;
  o.loss = RobustLoss::kTrivial;
  Rigid3d selected = Perturbed(p.cam_from_world, 0.3, Eigen::Vector3d(0.01, 0, 0));
  RefineAbsolutePose(p.camera, c.points2D, c.points3D_in_world, weights, o, &selected);
  EXPECT_LT(RotationErrorDegrees(selected, p.cam_from_world), 0.1);  // measured 0.027 deg
  EXPECT_LT(CentreError(selected, p.cam_from_world), 0.005);         // measured 0.15 cm
}

TEST(RefineAbsolutePose, RejectsBadInput) {
  PinholeCamera camera;
  camera.width = 640, camera.height = 480, camera.fx = camera.fy = 500, camera.cx = 320, camera.cy = 240;
  Rigid3d pose;
  const std::vector<Eigen::Vector2d> x2(3, Eigen::Vector2d(1, 2));
  const std::vector<Eigen::Vector3d> x3(3, Eigen::Vector3d(0, 0, 1));
  PoseRefinementOptions o;
  EXPECT_THROW(RefineAbsolutePose(camera, x2, {}, {}, o, &pose), std::invalid_argument);
  EXPECT_THROW(RefineAbsolutePose(camera, x2, x3, {1.0}, o, &pose), std::invalid_argument);
  EXPECT_THROW(RefineAbsolutePose(camera, x2, x3, {1.0, -1.0, 1.0}, o, &pose), std::invalid_argument);
  std::vector<Eigen::Vector3d> with_nan = x3;
  with_nan[1].x() = NAN;
  EXPECT_THROW(RefineAbsolutePose(camera, x2, with_nan, {}, o, &pose), std::invalid_argument);
  o.loss_scale = 0;
  EXPECT_THROW(RefineAbsolutePose(camera, x2, x3, {}, o, &pose), std::invalid_argument);
  EXPECT_NE(o.Validate().find("loss_scale"), std::string::npos);
  camera.fx = 0;
  EXPECT_THROW(RefineAbsolutePose(camera, x2, x3, {}, PoseRefinementOptions{}, &pose), std::invalid_argument);
}

}  // namespace
}  // namespace ugs
