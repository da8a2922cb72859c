// Bad and degenerate input: success = false with a reason, never a crash or
// a wild pose reported as a success.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>

#include "ugs/pnp/absolute_pose.h"
#include "ugs/fixtures/synthetic_pnp.h"

namespace ugs {
namespace {

SyntheticPnpProblem Problem(int n, double outliers, std::uint64_t seed) {
  SyntheticPnpOptions po;
  po.num_points = n;
  po.outlier_ratio = outliers;
  po.seed = seed;
  return MakeSyntheticPnpProblem(po);
}

UpnpRansacOptions Options() {
  UpnpRansacOptions o;
  o.max_reprojection_error = 2.0;
  return o;
}

bool Contains(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

TEST(UpnpDegenerate, TooFewCorrespondences) {
  const SyntheticPnpProblem p = Problem(20, 0, 41);
  UpnpRansacOptions o = Options();
  o.min_inliers = 6;
  for (int n = 0; n <= 5; ++n) {
    PnpCorrespondences c;
    c.points2D.assign(p.correspondences.points2D.begin(), p.correspondences.points2D.begin() + n);
    c.points3D_in_world.assign(p.correspondences.points3D_in_world.begin(),
                               p.correspondences.points3D_in_world.begin() + n);
    const AbsolutePoseResult r = EstimateAbsolutePoseUpnp(p.camera, c, o);
    EXPECT_FALSE(r.success);
    EXPECT_EQ(r.failure_reason, std::to_string(n) + " correspondences, at least 6 needed");
    EXPECT_EQ(r.inlier_mask.size(), static_cast<std::size_t>(n));
    EXPECT_FALSE(r.covariance_valid);
  }
  // Six exact correspondences are enough with min_inliers 6.
  PnpCorrespondences six;
  six.points2D.assign(p.correspondences.points2D.begin(), p.correspondences.points2D.begin() + 6);
  six.points3D_in_world.assign(p.correspondences.points3D_in_world.begin(),
                               p.correspondences.points3D_in_world.begin() + 6);
  const AbsolutePoseResult r = EstimateAbsolutePoseUpnp(p.camera, six, o);
  ASSERT_TRUE(r.success) << r.failure_reason;
  EXPECT_LT(RotationErrorDegrees(r.cam_from_world, p.cam_from_world), 0.5);  // measured 0.14 deg (1 px noise)
}

TEST(UpnpDegenerate, NonFiniteCorrespondencesAreLeftOut) {
  SyntheticPnpProblem p = Problem(300, 0.3, 42);
  const double inf = std::numeric_limits<double>::infinity();
  for (int i = 0; i < 300; i += 10) {
    if (i % 20 == 0)
      p.correspondences.points3D_in_world[i].y() = NAN;
    else
      p.correspondences.points2D[i].x() = inf;
  }
  p.correspondences.uncertainty[5] = NAN;  // a NaN uncertainty is just "least trusted"
  const AbsolutePoseResult r = EstimateAbsolutePoseUpnp(p.camera, p.correspondences, Options());
  ASSERT_TRUE(r.success) << r.failure_reason;
  EXPECT_EQ(r.num_valid_correspondences, 270);
  for (int i = 0; i < 300; i += 10) EXPECT_FALSE(r.inlier_mask[i]);
  EXPECT_LT(RotationErrorDegrees(r.cam_from_world, p.cam_from_world), 0.1);  // measured 0.027 deg

  // Nothing valid left: a reason, no pose.
  for (auto& x : p.correspondences.points3D_in_world) x.z() = NAN;
  const AbsolutePoseResult none = EstimateAbsolutePoseUpnp(p.camera, p.correspondences, Options());
  EXPECT_FALSE(none.success);
  EXPECT_TRUE(Contains(none.failure_reason, "0 correspondences, at least 12 needed")) << none.failure_reason;
  EXPECT_TRUE(Contains(none.failure_reason, "non-finite")) << none.failure_reason;
}

TEST(UpnpDegenerate, HugeCoordinates) {
  // 1e12 is beyond the valid range: every point is left out.
  SyntheticPnpProblem p = Problem(200, 0.3, 43);
  PnpCorrespondences far = p.correspondences;
  for (auto& x : far.points3D_in_world) x += Eigen::Vector3d(1e12, 0, 0);
  const AbsolutePoseResult r = EstimateAbsolutePoseUpnp(p.camera, far, Options());
  EXPECT_FALSE(r.success);
  EXPECT_TRUE(Contains(r.failure_reason, "0 correspondences")) << r.failure_reason;
  // 1e7 (UTM-like) is valid, and centring keeps the pose exact.
  const Eigen::Vector3d offset(4.1e6, 5.3e6, 250.0);
  PnpCorrespondences utm = p.correspondences;
  for (auto& x : utm.points3D_in_world) x += offset;
  Rigid3d truth = p.cam_from_world;
  truth.translation -= truth.rotation * offset;
  const AbsolutePoseResult shifted = EstimateAbsolutePoseUpnp(p.camera, utm, Options());
  const AbsolutePoseResult plain = EstimateAbsolutePoseUpnp(p.camera, p.correspondences, Options());
  ASSERT_TRUE(shifted.success && plain.success) << shifted.failure_reason;
  EXPECT_LT(RotationErrorDegrees(shifted.cam_from_world, truth), 0.1);  // measured 0.025 deg
  EXPECT_LT(CentreError(shifted.cam_from_world, truth), 0.005);         // measured 0.14 cm
  // The offset costs only double rounding at 5e6 m: measured 4.7e-9 m.
  EXPECT_LT(std::abs(CentreError(shifted.cam_from_world, truth) - CentreError(plain.cam_from_world, p.cam_from_world)),
            2e-8);
}

TEST(UpnpDegenerate, CollinearAndIdenticalPoints) {
  SyntheticPnpProblem p = Problem(100, 0, 44);
  PnpCorrespondences line = p.correspondences;
  for (std::size_t i = 0; i < line.points3D_in_world.size(); ++i)
    line.points3D_in_world[i] = Eigen::Vector3d(0.1 * i, 0.2 * i, 1.0 + 0.05 * i);
  AbsolutePoseResult r = EstimateAbsolutePoseUpnp(p.camera, line, Options());
  EXPECT_FALSE(r.success);
  EXPECT_EQ(r.failure_reason, "degenerate: 3D points collinear");
  PnpCorrespondences same = p.correspondences;
  for (auto& x : same.points3D_in_world) x = Eigen::Vector3d(1, 2, 3);
  r = EstimateAbsolutePoseUpnp(p.camera, same, Options());
  EXPECT_FALSE(r.success);
  EXPECT_EQ(r.failure_reason, "degenerate: all 3D points identical");
}

TEST(UpnpDegenerate, PointsBehindTheCamera) {
  // Every 3D point mirrored through the camera centre: each still projects to
  // its pixel, but only with negative depth. No rigid pose fits.
  SyntheticPnpProblem p = Problem(100, 0, 45);
  p.correspondences.uncertainty.clear();
  const Eigen::Vector3d centre = CameraCentreInWorld(p.cam_from_world);
  for (auto& x : p.correspondences.points3D_in_world) x = centre - (x - centre);
  const AbsolutePoseResult r = EstimateAbsolutePoseUpnp(p.camera, p.correspondences, Options());
  EXPECT_FALSE(r.success);
  EXPECT_TRUE(Contains(r.failure_reason, "no hypothesis")) << r.failure_reason;
}

TEST(UpnpDegenerate, PureOutliersGiveNoPose) {
  for (std::uint64_t seed = 0; seed < 3; ++seed) {
    const SyntheticPnpProblem p = Problem(500, 1.0, 46 + seed);
    const AbsolutePoseResult r = EstimateAbsolutePoseUpnp(p.camera, p.correspondences, Options());
    EXPECT_FALSE(r.success) << "seed " << seed << ": " << r.num_inliers << " inliers";
    EXPECT_TRUE(Contains(r.failure_reason, "no hypothesis with >= 12 inliers")) << r.failure_reason;
  }
}

TEST(UpnpDegenerate, CoplanarSceneWorksForBothSolvers) {
  SyntheticPnpProblem p = Problem(300, 0.4, 47);
  // Move every point onto the world plane z = 0 along its viewing ray... which
  // keeps the pixels: the correct 3D point of the same pixel on that plane.
  const Rigid3d world_from_cam = p.cam_from_world.Inverse();
  const Eigen::Vector3d centre = CameraCentreInWorld(p.cam_from_world);
  int kept = 0;
  PnpCorrespondences planar;
  std::vector<char> inlier;
  for (std::size_t i = 0; i < p.correspondences.points2D.size(); ++i) {
    const Eigen::Vector3d ray = p.correspondences.points3D_in_world[i] - centre;
    const Eigen::Vector3d plane_normal = world_from_cam.rotation * Eigen::Vector3d(0.3, -0.2, 1.0).normalized();
    const Eigen::Vector3d plane_point = world_from_cam * Eigen::Vector3d(0, 0, 2.5);
    const double s = (plane_point - centre).dot(plane_normal) / ray.dot(plane_normal);
    if (!(s > 0.2)) continue;
    planar.points2D.push_back(p.correspondences.points2D[i]);
    planar.points3D_in_world.push_back(centre + s * ray);
    inlier.push_back(p.is_inlier[i]);
    ++kept;
  }
  ASSERT_GT(kept, 200);
  for (const MinimalSolver solver : {MinimalSolver::kP3P, MinimalSolver::kEPnP}) {
    UpnpRansacOptions o = Options();
    o.solver = solver;
    const AbsolutePoseResult r = EstimateAbsolutePoseUpnp(p.camera, planar, o);
    ASSERT_TRUE(r.success) << r.failure_reason;
    // Measured worst of the two solvers: 0.039 deg / 0.19 cm.
    EXPECT_LT(RotationErrorDegrees(r.cam_from_world, p.cam_from_world), 0.15);
    EXPECT_LT(CentreError(r.cam_from_world, p.cam_from_world), 0.006);
  }
}

TEST(UpnpDegenerate, MismatchedSizesAndBadCamera) {
  SyntheticPnpProblem p = Problem(50, 0, 48);
  PnpCorrespondences c = p.correspondences;
  c.points3D_in_world.pop_back();
  AbsolutePoseResult r = EstimateAbsolutePoseUpnp(p.camera, c, Options());
  EXPECT_FALSE(r.success);
  EXPECT_EQ(r.failure_reason, "points2D has 50 entries but points3D_in_world 49");
  c = p.correspondences;
  c.uncertainty.resize(3);
  r = EstimateAbsolutePoseUpnp(p.camera, c, Options());
  EXPECT_EQ(r.failure_reason, "uncertainty has 3 entries for 50 correspondences");
  PinholeCamera bad = p.camera;
  bad.fx = 0;
  r = EstimateAbsolutePoseUpnp(bad, p.correspondences, Options());
  EXPECT_FALSE(r.success);
  EXPECT_TRUE(Contains(r.failure_reason, "camera: ")) << r.failure_reason;
  UpnpRansacOptions o = Options();
  o.confidence = 1.0;
  r = EstimateAbsolutePoseUpnp(p.camera, p.correspondences, o);
  EXPECT_FALSE(r.success);
  EXPECT_TRUE(Contains(r.failure_reason, "options: confidence")) << r.failure_reason;
}

TEST(UpnpOptions, ValidateNamesTheField) {
  EXPECT_EQ(UpnpRansacOptions().Validate(), "");
  auto expect = [](const std::string& field, auto change) {
    UpnpRansacOptions o;
    change(o);
    EXPECT_TRUE(Contains(o.Validate(), field)) << field << ": " << o.Validate();
  };
  expect("max_reprojection_error", [](UpnpRansacOptions& o) { o.max_reprojection_error = 0; });
  expect("max_reprojection_error", [](UpnpRansacOptions& o) { o.max_reprojection_error = NAN; });
  expect("min_iterations", [](UpnpRansacOptions& o) { o.min_iterations = -1; });
  expect("max_iterations", [](UpnpRansacOptions& o) { o.max_iterations = 10, o.min_iterations = 20; });
  expect("confidence", [](UpnpRansacOptions& o) { o.confidence = 0; });
  expect("sample_size", [](UpnpRansacOptions& o) { o.sample_size = 2; });
  expect("sample_size", [](UpnpRansacOptions& o) { o.solver = MinimalSolver::kEPnP, o.sample_size = 3; });
  expect("beta", [](UpnpRansacOptions& o) { o.beta = -1; });
  expect("epsilon", [](UpnpRansacOptions& o) { o.epsilon = -1e-3; });
  expect("percentile_low", [](UpnpRansacOptions& o) { o.percentile_low = 95, o.percentile_high = 5; });
  expect("local_optimization_iterations", [](UpnpRansacOptions& o) { o.local_optimization_iterations = -1; });
  expect("refinement_loss_scale", [](UpnpRansacOptions& o) { o.refinement_loss_scale = -1; });
  expect("refinement_threshold_factor", [](UpnpRansacOptions& o) { o.refinement_threshold_factor = 0.5; });
  expect("refinement_iterations", [](UpnpRansacOptions& o) { o.refinement_iterations = -1; });
  expect("min_inliers", [](UpnpRansacOptions& o) { o.min_inliers = 3; });
  EXPECT_EQ(UpnpRansacOptions().EffectiveSampleSize(), 3);
  UpnpRansacOptions epnp;
  epnp.solver = MinimalSolver::kEPnP;
  EXPECT_EQ(epnp.EffectiveSampleSize(), 6);
}

}  // namespace
}  // namespace ugs
