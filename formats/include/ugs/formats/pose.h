// Rigid poses. The project holds every camera pose as cam_from_world
// (x_cam = R * x_world + t, OpenCV camera axes: x right, y down, z forward),
// the COLMAP convention, and converts at the edges.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace ugs {

struct Rigid3d {
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();

  Rigid3d() = default;
  Rigid3d(const Eigen::Quaterniond& q, const Eigen::Vector3d& t)
      : rotation(q.normalized()), translation(t) {}

  Eigen::Vector3d operator*(const Eigen::Vector3d& x) const {
    return rotation * x + translation;
  }
  Rigid3d operator*(const Rigid3d& b) const {
    return Rigid3d(rotation * b.rotation, rotation * b.translation + translation);
  }
  Rigid3d Inverse() const {
    const Eigen::Quaterniond q_inv = rotation.conjugate();
    return Rigid3d(q_inv, -(q_inv * translation));
  }
  Eigen::Matrix4d ToMatrix4() const {
    Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
    m.topLeftCorner<3, 3>() = rotation.toRotationMatrix();
    m.topRightCorner<3, 1>() = translation;
    return m;
  }
};

// The camera at eye looking at target, its image y axis along -up (OpenCV
// axes: z forward, y down). up must not be parallel to target - eye.
Rigid3d CamFromWorldLookingAt(const Eigen::Vector3d& eye, const Eigen::Vector3d& target, const Eigen::Vector3d& up);

// cam_from_world of a camera; its centre in the world is -R^T t.
Eigen::Vector3d CameraCentreInWorld(const Rigid3d& cam_from_world);

// From / to a world_from_cam 4x4 (OpenCV camera axes). Throws
// std::invalid_argument if the rotation block is not a rotation within 1e-4 or
// the last row is not (0 0 0 1).
Rigid3d CamFromWorldFromWorldFromCamMatrix(const Eigen::Matrix4d& world_from_cam);
Eigen::Matrix4d WorldFromCamMatrix(const Rigid3d& cam_from_world);

// COLMAP images.txt: qvec = (w, x, y, z), tvec: both already cam_from_world.
// Throws std::invalid_argument on a non-finite or zero quaternion.
Rigid3d CamFromWorldFromColmap(const Eigen::Vector4d& qvec_wxyz, const Eigen::Vector3d& tvec);
void ToColmap(const Rigid3d& cam_from_world, Eigen::Vector4d* qvec_wxyz, Eigen::Vector3d* tvec);

// NeRF / instant-ngp transform_matrix: camera-to-world with OpenGL camera axes
// (x right, y up, z backwards). Same validation as the 4x4 above.
Rigid3d CamFromWorldFromNerfTransform(const Eigen::Matrix4d& transform_matrix);
Eigen::Matrix4d NerfTransform(const Rigid3d& cam_from_world);

}  // namespace ugs
