#include "ugs/pnp/epnp.h"

#include <gtest/gtest.h>

#include <random>
#include <vector>

#include "pnp/pnp_test_util.h"

namespace ugs {
namespace {

using test::PoseDistance;
using test::RandomPose;
using test::Uniform;

struct Problem {
  PoseRt truth;
  std::vector<Eigen::Vector3d> world;
  std::vector<Eigen::Vector2d> normalized;
};

// count points in front of the camera; planar: on a random plane of the
// world (z = 0 in a random frame), seen from the front.
Problem RandomProblem(std::mt19937_64& rng, int count, bool planar, double noise = 0, double thickness = 0) {
  Problem p;
  p.truth = RandomPose(rng);
  // The plane (camera frame): through (0, 0, 4), its normal within ~70 deg of
  // the optical axis.
  std::normal_distribution<double> normal;
  const Eigen::Vector3d plane_normal =
      Eigen::Vector3d(Uniform(rng, -1.5, 1.5), Uniform(rng, -1.5, 1.5), 1.0).normalized();
  const Eigen::Vector3d e1 = plane_normal.cross(Eigen::Vector3d::UnitX()).normalized();
  const Eigen::Vector3d e2 = plane_normal.cross(e1);
  while (static_cast<int>(p.world.size()) < count) {
    Eigen::Vector3d world;
    if (planar) {
      const Eigen::Vector3d c = Eigen::Vector3d(0, 0, 4) + Uniform(rng, -2, 2) * e1 + Uniform(rng, -2, 2) * e2 +
                                thickness * Uniform(rng, -1, 1) * plane_normal;
      world = p.truth.rotation.transpose() * (c - p.truth.translation);
    } else {
      const Eigen::Vector3d c(Uniform(rng, -1.5, 1.5), Uniform(rng, -1.5, 1.5), Uniform(rng, 2, 6));
      world = p.truth.rotation.transpose() * (c - p.truth.translation);
    }
    const Eigen::Vector3d c = p.truth * world;
    if (c.z() < 0.5) continue;
    p.world.push_back(world);
    p.normalized.emplace_back(c.x() / c.z() + noise * normal(rng), c.y() / c.z() + noise * normal(rng));
  }
  return p;
}

TEST(EPnP, ExactOnRandomNonPlanarProblems) {
  std::mt19937_64 rng(11);
  for (const int count : {5, 6, 10, 100}) {
    double worst = 0;
    for (int trial = 0; trial < 100; ++trial) {
      const Problem p = RandomProblem(rng, count, false);
      PoseRt pose;
      ASSERT_TRUE(SolveEPnP(p.normalized.data(), p.world.data(), count, &pose)) << count << " points";
      worst = std::max(worst, PoseDistance(pose, p.truth));
    }
    EXPECT_LT(worst, 1e-8) << count << " points, worst of 100";
  }
}

TEST(EPnP, ExactOnRandomPlanarProblems) {
  std::mt19937_64 rng(12);
  for (const int count : {4, 6, 20, 100}) {
    double worst = 0;
    for (int trial = 0; trial < 100; ++trial) {
      const Problem p = RandomProblem(rng, count, true);
      PoseRt pose;
      ASSERT_TRUE(SolveEPnP(p.normalized.data(), p.world.data(), count, &pose)) << count << " points";
      worst = std::max(worst, PoseDistance(pose, p.truth));
    }
    EXPECT_LT(worst, 1e-8) << count << " planar points";
  }
}

TEST(EPnP, AccurateWithNoise) {
  // 0.5 px at f = 500: the pose is within a fraction of a degree.
  std::mt19937_64 rng(13);
  for (const bool planar : {false, true}) {
    for (int trial = 0; trial < 50; ++trial) {
      const Problem p = RandomProblem(rng, 100, planar, 0.5 / 500.0);
      PoseRt pose;
      ASSERT_TRUE(SolveEPnP(p.normalized.data(), p.world.data(), 100, &pose));
      // Measured worst over the 100 trials: 0.21 deg.
      EXPECT_LT(RotationAngleDegrees(pose.rotation, p.truth.rotation), 0.7) << "planar " << planar;
    }
  }
}

TEST(EPnP, RejectsDegenerateInput) {
  std::mt19937_64 rng(14);
  Problem p = RandomProblem(rng, 10, false);
  PoseRt pose;
  EXPECT_FALSE(SolveEPnP(p.normalized.data(), p.world.data(), 3, &pose));
  // Four general points leave a 4-dimensional null space the linearisations
  // cannot resolve: refused rather than answered wrongly.
  EXPECT_FALSE(SolveEPnP(p.normalized.data(), p.world.data(), 4, &pose));
  std::vector<Eigen::Vector3d> collinear(10), same(10, p.world[0]);
  for (int i = 0; i < 10; ++i) collinear[i] = p.world[0] + i * (p.world[1] - p.world[0]);
  EXPECT_FALSE(SolveEPnP(p.normalized.data(), collinear.data(), 10, &pose));
  EXPECT_FALSE(SolveEPnP(p.normalized.data(), same.data(), 10, &pose));
  p.world[3].x() = NAN;
  EXPECT_FALSE(SolveEPnP(p.normalized.data(), p.world.data(), 10, &pose));
}

TEST(EPnP, NearPlanarPointsStillSolve) {
  // The points span 4 x 4 m. 1 mm off the plane is above the planar switch:
  // the general branch, still exact. 1 um is below it: the planar branch,
  // whose model ignores the 1 um, so the pose is close but not exact.
  std::mt19937_64 rng(15);
  for (const double thickness : {1e-3, 1e-6}) {
    double worst = 0;
    for (int trial = 0; trial < 50; ++trial) {
      const Problem p = RandomProblem(rng, 20, true, 0, thickness);
      PoseRt pose;
      ASSERT_TRUE(SolveEPnP(p.normalized.data(), p.world.data(), 20, &pose));
      worst = std::max(worst, PoseDistance(pose, p.truth));
    }
    EXPECT_LT(worst, thickness > 1e-4 ? 1e-8 : 1e-3) << "thickness " << thickness;
  }
}

}  // namespace
}  // namespace ugs
