#include "ugs/formats/pose.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>

namespace ugs {
namespace {

Rigid3d RandomPose(std::mt19937* rng) {
  std::normal_distribution<double> normal;
  const Eigen::Quaterniond q(normal(*rng), normal(*rng), normal(*rng), normal(*rng));
  return Rigid3d(q, Eigen::Vector3d(normal(*rng), normal(*rng), normal(*rng)) * 5);
}

// Poses are equal when they move points identically (q and -q agree).
void ExpectSamePose(const Rigid3d& a, const Rigid3d& b, double tolerance = 1e-12) {
  for (const Eigen::Vector3d& x : {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(1, 0, 0),
                                   Eigen::Vector3d(0, 1, 0), Eigen::Vector3d(0, 0, 1)}) {
    EXPECT_LT((a * x - b * x).norm(), tolerance) << "at " << x.transpose();
  }
}

template <typename F>
std::string ThrownMessage(F f) {
  try {
    f();
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  ADD_FAILURE() << "expected std::invalid_argument";
  return "";
}

TEST(PoseTest, WorldFromCamMatrixRoundTrip) {
  std::mt19937 rng(1);
  for (int i = 0; i < 100; ++i) {
    const Rigid3d cam_from_world = RandomPose(&rng);
    const Eigen::Matrix4d world_from_cam = WorldFromCamMatrix(cam_from_world);
    EXPECT_TRUE(world_from_cam.isApprox(cam_from_world.ToMatrix4().inverse(), 1e-12));
    ExpectSamePose(CamFromWorldFromWorldFromCamMatrix(world_from_cam), cam_from_world);
  }
}

TEST(PoseTest, ColmapRoundTrip) {
  std::mt19937 rng(2);
  for (int i = 0; i < 100; ++i) {
    const Rigid3d cam_from_world = RandomPose(&rng);
    Eigen::Vector4d qvec;
    Eigen::Vector3d tvec;
    ToColmap(cam_from_world, &qvec, &tvec);
    EXPECT_GE(qvec[0], 0);
    EXPECT_NEAR(qvec.norm(), 1, 1e-14);
    ExpectSamePose(CamFromWorldFromColmap(qvec, tvec), cam_from_world);
    // COLMAP's qvec/tvec are cam_from_world as they are: x_cam = R x + t.
    const Eigen::Quaterniond q(qvec[0], qvec[1], qvec[2], qvec[3]);
    const Eigen::Vector3d x(0.3, -2, 7);
    EXPECT_LT(((q * x + tvec) - cam_from_world * x).norm(), 1e-12);
  }
}

TEST(PoseTest, ColmapUnnormalisedQuaternionIsNormalised) {
  const Rigid3d pose = CamFromWorldFromColmap({2, 0, 0, 0}, {1, 2, 3});
  EXPECT_NEAR(pose.rotation.norm(), 1, 1e-15);
  EXPECT_LT((pose * Eigen::Vector3d::Zero() - Eigen::Vector3d(1, 2, 3)).norm(), 1e-15);
}

TEST(PoseTest, NerfTransformRoundTrip) {
  std::mt19937 rng(3);
  for (int i = 0; i < 100; ++i) {
    const Rigid3d cam_from_world = RandomPose(&rng);
    const Eigen::Matrix4d transform = NerfTransform(cam_from_world);
    ExpectSamePose(CamFromWorldFromNerfTransform(transform), cam_from_world);
    // c2w_cv = c2w_gl * diag(1, -1, -1, 1).
    const Eigen::Matrix4d flip = Eigen::Vector4d(1, -1, -1, 1).asDiagonal();
    EXPECT_TRUE((transform * flip).isApprox(WorldFromCamMatrix(cam_from_world), 1e-12));
  }
}

// An OpenGL camera at (1, 2, 3) with identity rotation looks down world -z
// with world +y up. In OpenCV axes that camera looks along its +z, which is
// world -z, and its +y (down in the image) is world -y.
TEST(PoseTest, KnownNerfCase) {
  Eigen::Matrix4d c2w_gl = Eigen::Matrix4d::Identity();
  c2w_gl.topRightCorner<3, 1>() = Eigen::Vector3d(1, 2, 3);
  const Rigid3d cam_from_world = CamFromWorldFromNerfTransform(c2w_gl);

  EXPECT_LT((CameraCentreInWorld(cam_from_world) - Eigen::Vector3d(1, 2, 3)).norm(), 1e-15);
  // 3 units in front of the camera: on the optical axis at depth 3.
  EXPECT_LT((cam_from_world * Eigen::Vector3d(1, 2, 0) - Eigen::Vector3d(0, 0, 3)).norm(), 1e-15);
  // World +x is image right; world +y (up) is image up, i.e. OpenCV -y.
  EXPECT_LT((cam_from_world * Eigen::Vector3d(2, 2, 0) - Eigen::Vector3d(1, 0, 3)).norm(), 1e-15);
  EXPECT_LT((cam_from_world * Eigen::Vector3d(1, 3, 0) - Eigen::Vector3d(0, -1, 3)).norm(), 1e-15);
  // The camera's z axis in the world.
  const Eigen::Vector3d forward = cam_from_world.rotation.conjugate() * Eigen::Vector3d::UnitZ();
  EXPECT_LT((forward - Eigen::Vector3d(0, 0, -1)).norm(), 1e-15);
}

// A camera at (1, 2, 3) turned 90 degrees about world y (OpenGL axes): it
// looks down world -x.
TEST(PoseTest, KnownRotatedNerfCase) {
  Eigen::Matrix4d c2w_gl = Eigen::Matrix4d::Identity();
  c2w_gl.topLeftCorner<3, 3>() =
      Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitY()).toRotationMatrix();
  c2w_gl.topRightCorner<3, 1>() = Eigen::Vector3d(1, 2, 3);
  const Rigid3d cam_from_world = CamFromWorldFromNerfTransform(c2w_gl);
  EXPECT_LT((cam_from_world * Eigen::Vector3d(-4, 2, 3) - Eigen::Vector3d(0, 0, 5)).norm(), 1e-12);
  EXPECT_LT((cam_from_world * Eigen::Vector3d(-4, 2, 2) - Eigen::Vector3d(1, 0, 5)).norm(), 1e-12);
}

TEST(PoseTest, CameraCentreInWorld) {
  std::mt19937 rng(4);
  const Rigid3d cam_from_world = RandomPose(&rng);
  const Eigen::Vector3d centre = CameraCentreInWorld(cam_from_world);
  EXPECT_LT((cam_from_world * centre).norm(), 1e-12);
  const Eigen::Matrix3d r = cam_from_world.rotation.toRotationMatrix();
  EXPECT_LT((centre + r.transpose() * cam_from_world.translation).norm(), 1e-12);
}

TEST(PoseTest, SlightlyNonOrthonormalRotationIsAcceptedAndCleaned) {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() =
      Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  m(0, 1) += 2e-5;  // rounding noise of a text file
  const Rigid3d pose = CamFromWorldFromWorldFromCamMatrix(m);
  const Eigen::Matrix3d r = pose.rotation.toRotationMatrix();
  EXPECT_LT((r.transpose() * r - Eigen::Matrix3d::Identity()).norm(), 1e-14);
  EXPECT_LT((r.transpose() - m.topLeftCorner<3, 3>()).norm(), 1e-4);
}

TEST(PoseTest, InvalidMatricesThrowWithReason) {
  Eigen::Matrix4d scaled = Eigen::Matrix4d::Identity();
  scaled.topLeftCorner<3, 3>() *= 2;
  EXPECT_NE(
      ThrownMessage([&] { CamFromWorldFromWorldFromCamMatrix(scaled); }).find("not orthonormal"),
      std::string::npos);

  Eigen::Matrix4d nan = Eigen::Matrix4d::Identity();
  nan(1, 3) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_NE(ThrownMessage([&] { CamFromWorldFromNerfTransform(nan); }).find("non-finite"),
            std::string::npos);

  Eigen::Matrix4d last_row = Eigen::Matrix4d::Identity();
  last_row(3, 0) = 0.5;
  EXPECT_NE(ThrownMessage([&] { CamFromWorldFromNerfTransform(last_row); }).find("last row"),
            std::string::npos);

  Eigen::Matrix4d reflection = Eigen::Matrix4d::Identity();
  reflection(2, 2) = -1;
  const std::string message =
      ThrownMessage([&] { CamFromWorldFromWorldFromCamMatrix(reflection); });
  EXPECT_NE(message.find("reflection"), std::string::npos);
  EXPECT_NE(message.find("[1 0 0 0; 0 1 0 0; 0 0 -1 0; 0 0 0 1]"), std::string::npos) << message;
}

TEST(PoseTest, InvalidColmapPosesThrow) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_NE(ThrownMessage([&] {
              CamFromWorldFromColmap({0, 0, 0, 0}, {1, 2, 3});
            }).find("zero"),
            std::string::npos);
  EXPECT_NE(ThrownMessage([&] {
              CamFromWorldFromColmap({1, nan, 0, 0}, {1, 2, 3});
            }).find("non-finite"),
            std::string::npos);
  EXPECT_NE(ThrownMessage([&] {
              CamFromWorldFromColmap({1, 0, 0, 0}, {1, nan, 3});
            }).find("non-finite"),
            std::string::npos);
  Eigen::Vector3d t;
  EXPECT_THROW(ToColmap(Rigid3d(), nullptr, &t), std::invalid_argument);
}

}  // namespace
}  // namespace ugs

namespace ugs {
namespace {

TEST(PoseLookAt, CameraLooksAtTheTargetWithUpAboveTheImageCentre) {
  const Eigen::Vector3d eye(1, 2, 3), target(-1, 0.5, 7), up(0, 0, 1);
  const Rigid3d cam_from_world = CamFromWorldLookingAt(eye, target, up);
  const Eigen::Vector3d target_in_cam = cam_from_world * target;
  EXPECT_NEAR(target_in_cam.x(), 0.0, 1e-12);
  EXPECT_NEAR(target_in_cam.y(), 0.0, 1e-12);
  EXPECT_NEAR(target_in_cam.z(), (target - eye).norm(), 1e-12);
  EXPECT_LT((cam_from_world * (target + up)).y(), 0.0);  // up is towards -y (image top)
  EXPECT_NEAR((CameraCentreInWorld(cam_from_world) - eye).norm(), 0.0, 1e-12);
}

}  // namespace
}  // namespace ugs
