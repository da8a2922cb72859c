#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>

#include "ugs/pnp/absolute_pose.h"
#include "ugs/fixtures/synthetic_pnp.h"

namespace ugs {
namespace {

TEST(OpenCvBaseline, GsCprEpnpRecoversThePose) {
  SyntheticPnpOptions po;
  po.num_points = 300;
  po.outlier_ratio = 0.3;
  po.seed = 51;
  SyntheticPnpProblem p = MakeSyntheticPnpProblem(po);
  p.correspondences.points2D[7].x() = NAN;  // left out, never an inlier
  for (const int flags : {int(cv::SOLVEPNP_EPNP), int(cv::SOLVEPNP_P3P), int(cv::USAC_DEFAULT)}) {
    OpenCvRansacOptions o;
    o.flags = flags;
    o.max_reprojection_error = 2.0;
    const AbsolutePoseResult r = EstimateAbsolutePoseOpenCv(p.camera, p.correspondences, o);
    ASSERT_TRUE(r.success) << OpenCvPnpFlagName(flags) << ": " << r.failure_reason;
    // Measured worst of the three flags: 0.087 deg / 0.28 cm.
    EXPECT_LT(RotationErrorDegrees(r.cam_from_world, p.cam_from_world), 0.3) << OpenCvPnpFlagName(flags);
    EXPECT_LT(CentreError(r.cam_from_world, p.cam_from_world), 0.01) << OpenCvPnpFlagName(flags);
    EXPECT_EQ(r.num_valid_correspondences, 299);
    EXPECT_FALSE(r.inlier_mask[7]);
    EXPECT_EQ(r.num_inliers, std::count(r.inlier_mask.begin(), r.inlier_mask.end(), 1));
    int false_positive = 0;
    for (std::size_t i = 0; i < r.inlier_mask.size(); ++i) false_positive += r.inlier_mask[i] && !p.is_inlier[i];
    EXPECT_LE(false_positive, 2);
    EXPECT_GT(r.num_inliers, 150);
    // The truncated Rayleigh rms of 1 px noise cut at 2 px, 1.172 px
    // (ransac_test.cc); measured 1.24.
    EXPECT_NEAR(r.rms_reprojection_error, 1.172, 0.15) << OpenCvPnpFlagName(flags);
  }
}

TEST(OpenCvBaseline, BadInputFails) {
  SyntheticPnpOptions po;
  po.num_points = 5;
  po.outlier_ratio = 0;
  po.seed = 52;
  const SyntheticPnpProblem p = MakeSyntheticPnpProblem(po);
  OpenCvRansacOptions o;
  AbsolutePoseResult r = EstimateAbsolutePoseOpenCv(p.camera, p.correspondences, o);
  EXPECT_FALSE(r.success);
  EXPECT_EQ(r.failure_reason, "5 correspondences, at least 6 needed");
  o.flags = 99;
  r = EstimateAbsolutePoseOpenCv(p.camera, p.correspondences, o);
  EXPECT_FALSE(r.success);
  EXPECT_NE(r.failure_reason.find("options: flags"), std::string::npos) << r.failure_reason;
  o = OpenCvRansacOptions();
  EXPECT_EQ(o.Validate(), "");
  o.iterations = 0;
  EXPECT_NE(o.Validate().find("iterations"), std::string::npos);
  o = OpenCvRansacOptions();
  o.confidence = 1.5;
  EXPECT_NE(o.Validate().find("confidence"), std::string::npos);
  EXPECT_EQ(OpenCvPnpFlagName(cv::SOLVEPNP_EPNP), "EPNP");
  EXPECT_EQ(OpenCvPnpFlagName(cv::USAC_MAGSAC), "USAC_MAGSAC");
}

}  // namespace
}  // namespace ugs
