#include "ugs/query_sets/scene_scale.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <fstream>
#include <stdexcept>

#include "eval_test_util.h"

namespace ugs {
namespace {

// A camera at centre looking at target (OpenCV axes: z forward).
Rigid3d LookingAt(const Eigen::Vector3d& centre, const Eigen::Vector3d& target) {
  const Eigen::Vector3d z = (target - centre).normalized();
  const Eigen::Vector3d x = Eigen::Vector3d::UnitZ().cross(z).normalized();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Matrix3d world_from_cam;
  world_from_cam << x, y, z;
  const Eigen::Matrix3d cam_from_world = world_from_cam.transpose();
  return Rigid3d(Eigen::Quaterniond(cam_from_world), -(cam_from_world * centre));
}

// Cameras on a ring of radius r around target, at heights h, all looking at it.
std::vector<Rigid3d> Ring(const Eigen::Vector3d& target, double r, int n) {
  std::vector<Rigid3d> cameras;
  for (int i = 0; i < n; ++i) {
    const double a = 2 * M_PI * i / n;
    cameras.push_back(LookingAt(target + Eigen::Vector3d(r * std::cos(a), r * std::sin(a), 0.3 * (i % 3)), target));
  }
  return cameras;
}

TEST(CameraToObject, FindsThePointTheCamerasLookAtAndTheirDistance) {
  const Eigen::Vector3d target(1.0, -2.0, 0.5);
  const CameraToObject estimate = EstimateCameraToObject(Ring(target, 3.0, 24));
  EXPECT_LT((estimate.point_in_world - target).norm(), 1e-9);
  // Heights 0, 0.3, 0.6 above the target's plane: distances 3, 3.015, 3.059.
  EXPECT_NEAR(estimate.median_distance, std::hypot(3.0, 0.3), 1e-9);
  EXPECT_EQ(estimate.cameras, 24u);
  EXPECT_DOUBLE_EQ(estimate.fraction_in_front, 1.0);
}

TEST(CameraToObject, RejectsTooFewParallelOrOutwardCameras) {
  EXPECT_THROW(EstimateCameraToObject({Rigid3d()}), std::invalid_argument);
  // A row of cameras all looking along +z: parallel axes.
  std::vector<Rigid3d> parallel;
  for (int i = 0; i < 5; ++i) parallel.push_back(LookingAt(Eigen::Vector3d(i, 0, 0), Eigen::Vector3d(i, 0, 5)));
  EXPECT_THROW(EstimateCameraToObject(parallel), std::invalid_argument);
  // Looking outward from a ring: the axes meet behind every camera.
  std::vector<Rigid3d> outward;
  for (int i = 0; i < 8; ++i) {
    const double a = 2 * M_PI * i / 8;
    const Eigen::Vector3d c(std::cos(a), std::sin(a), 0);
    outward.push_back(LookingAt(c, 2 * c));
  }
  try {
    EstimateCameraToObject(outward);
    FAIL() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("behind"), std::string::npos) << e.what();
  }
}

// Two scenes, 1 m and 2 m from their objects; errors 1, 3 cm (scene a) and
// 2, 8 cm (scene b): relative errors 1, 3, 1, 4 %, median 2 %; median error
// 2.5 cm. A scene 10 units from its object: scale = 0.02 * 10 / 0.025 = 8.
TEST(ScalePriorsToScene, MatchesTheDatasetsMedianRelativeError) {
  eval_test::TempDir dir;
  PriorErrorDistribution distribution;
  const double distances[2] = {1.0, 2.0};
  for (int s = 0; s < 2; ++s) {
    PriorSource source;
    source.scene = s == 0 ? "a" : "b";
    source.dataset = "7Scenes_pgt";
    source.truth_path = dir.File(source.scene + "_test.txt");
    std::ofstream out(source.truth_path);
    out.precision(17);
    int i = 0;
    for (const Rigid3d& pose : Ring(Eigen::Vector3d::Zero(), distances[s], 12)) {
      const Eigen::Quaterniond& q = pose.rotation;
      out << "frame-" << i++ << ".png " << q.w() << " " << q.x() << " " << q.y() << " " << q.z() << " "
          << pose.translation.x() << " " << pose.translation.y() << " " << pose.translation.z() << " 500\n";
    }
    distribution.sources.push_back(source);
  }
  for (const auto& [e, s] : std::vector<std::pair<double, int>>{{0.01, 0}, {0.03, 0}, {0.02, 1}, {0.08, 1}}) {
    PriorError error;
    error.translation_m = e;
    distribution.errors.push_back(error);
    distribution.source_of_error.push_back(s);
  }
  const PriorScaleToScene scale = ScalePriorsToScene(distribution, Ring(Eigen::Vector3d(5, 5, 5), 10.0, 12));
  // The ring's heights (0, 0.3, 0.6) make its median distance
  // hypot(r, 0.3): for r = 1, 2 and 10.
  const double da = std::hypot(1.0, 0.3), db = std::hypot(2.0, 0.3), d = std::hypot(10.0, 0.3);
  ASSERT_EQ(scale.dataset_distances.size(), 2u);
  EXPECT_NEAR(scale.dataset_distances[0].distance_m, da, 1e-9);
  EXPECT_NEAR(scale.dataset_distances[1].distance_m, db, 1e-9);
  const double relative = 0.5 * (0.03 / da + 0.02 / db);  // the two middle of 0.01/da, 0.03/da, 0.02/db, 0.08/db
  EXPECT_NEAR(scale.dataset_relative_error, relative, 1e-12);
  EXPECT_NEAR(scale.dataset_median_error_m, 0.025, 1e-12);
  EXPECT_NEAR(scale.scene_distance, d, 1e-9);
  EXPECT_NEAR(scale.scale, relative * d / 0.025, 1e-9);

  distribution.sources[1].truth_path.clear();  // Cambridge: no ground-truth cameras
  EXPECT_THROW(ScalePriorsToScene(distribution, Ring(Eigen::Vector3d::Zero(), 10.0, 12)), std::invalid_argument);
}

}  // namespace
}  // namespace ugs
