#include "ugs/formats/pose.h"

#include <Eigen/SVD>
#include <sstream>
#include <stdexcept>
#include <string>

namespace ugs {
namespace {

// OpenGL (x right, y up, z backwards) <-> OpenCV (x right, y down, z forward)
// camera axes: flip y and z. Its own inverse.
Eigen::Matrix4d GlFromCvAxes() { return Eigen::Vector4d(1, -1, -1, 1).asDiagonal(); }

std::string MatrixText(const Eigen::Matrix4d& m) {
  std::ostringstream text;
  text.precision(9);
  text << "[";
  for (int r = 0; r < 4; ++r) {
    text << (r ? "; " : "");
    for (int c = 0; c < 4; ++c) text << (c ? " " : "") << m(r, c);
  }
  text << "]";
  return text.str();
}

// Throws unless m is a finite rigid transform (rotation within 1e-4).
void CheckRigidMatrix(const Eigen::Matrix4d& m) {
  const auto fail = [&](const std::string& why) {
    throw std::invalid_argument("not a rigid 4x4 transform (" + why + "): " + MatrixText(m));
  };
  if (!m.allFinite()) fail("non-finite entry");
  if ((m.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).cwiseAbs().maxCoeff() > 1e-9) {
    fail("last row is not 0 0 0 1");
  }
  const Eigen::Matrix3d r = m.topLeftCorner<3, 3>();
  const double orthogonality_error =
      (r.transpose() * r - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  if (orthogonality_error > 1e-4) fail("rotation block is not orthonormal");
  if (r.determinant() < 0) fail("rotation block is a reflection (determinant < 0)");
}

// Files store rotations rounded to a few digits; the nearest rotation (polar
// decomposition) removes that noise instead of letting the quaternion
// conversion pick an arbitrary nearby one.
Eigen::Quaterniond NearestRotation(const Eigen::Matrix3d& r) {
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(r, Eigen::ComputeFullU | Eigen::ComputeFullV);
  return Eigen::Quaterniond(svd.matrixU() * svd.matrixV().transpose());
}

}  // namespace

Eigen::Vector3d CameraCentreInWorld(const Rigid3d& cam_from_world) {
  return -(cam_from_world.rotation.conjugate() * cam_from_world.translation);
}

Rigid3d CamFromWorldFromWorldFromCamMatrix(const Eigen::Matrix4d& world_from_cam) {
  CheckRigidMatrix(world_from_cam);
  const Rigid3d world_from_cam_pose(NearestRotation(world_from_cam.topLeftCorner<3, 3>()),
                                    world_from_cam.topRightCorner<3, 1>());
  return world_from_cam_pose.Inverse();
}

Eigen::Matrix4d WorldFromCamMatrix(const Rigid3d& cam_from_world) {
  return cam_from_world.Inverse().ToMatrix4();
}

Rigid3d CamFromWorldFromColmap(const Eigen::Vector4d& qvec_wxyz, const Eigen::Vector3d& tvec) {
  if (!qvec_wxyz.allFinite() || !tvec.allFinite()) {
    std::ostringstream text;
    text.precision(9);
    text << "non-finite COLMAP pose: qvec " << qvec_wxyz.transpose() << ", tvec "
         << tvec.transpose();
    throw std::invalid_argument(text.str());
  }
  if (qvec_wxyz.norm() < 1e-12) throw std::invalid_argument("COLMAP qvec is zero");
  return Rigid3d(Eigen::Quaterniond(qvec_wxyz[0], qvec_wxyz[1], qvec_wxyz[2], qvec_wxyz[3]), tvec);
}

void ToColmap(const Rigid3d& cam_from_world, Eigen::Vector4d* qvec_wxyz, Eigen::Vector3d* tvec) {
  if (qvec_wxyz == nullptr || tvec == nullptr) {
    throw std::invalid_argument("ToColmap: null output pointer");
  }
  Eigen::Quaterniond q = cam_from_world.rotation.normalized();
  // q and -q are the same rotation; a non-negative w makes the output unique.
  if (q.w() < 0) q.coeffs() = -q.coeffs();
  *qvec_wxyz << q.w(), q.x(), q.y(), q.z();
  *tvec = cam_from_world.translation;
}

Rigid3d CamFromWorldFromNerfTransform(const Eigen::Matrix4d& transform_matrix) {
  CheckRigidMatrix(transform_matrix);
  return CamFromWorldFromWorldFromCamMatrix(transform_matrix * GlFromCvAxes());
}

Eigen::Matrix4d NerfTransform(const Rigid3d& cam_from_world) {
  return WorldFromCamMatrix(cam_from_world) * GlFromCvAxes();
}

Rigid3d CamFromWorldLookingAt(const Eigen::Vector3d& eye, const Eigen::Vector3d& target, const Eigen::Vector3d& up) {
  const Eigen::Vector3d z = (target - eye).normalized();
  const Eigen::Vector3d x = z.cross(up).normalized();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Matrix3d world_from_cam_rotation;
  world_from_cam_rotation << x, y, z;
  const Eigen::Matrix3d cam_from_world_rotation = world_from_cam_rotation.transpose();
  return Rigid3d(Eigen::Quaterniond(cam_from_world_rotation), -cam_from_world_rotation * eye);
}

}  // namespace ugs
