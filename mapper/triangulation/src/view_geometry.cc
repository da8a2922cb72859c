#include "view_geometry.h"

namespace ugs::triangulation_internal {

Eigen::Matrix3d FundamentalMatrix(const ViewGeometry& a, const ViewGeometry& b) {
  const Eigen::Matrix3d R_ba = b.R * a.R.transpose();
  const Eigen::Vector3d t_ba = b.t - R_ba * a.t;
  Eigen::Matrix3d tx;
  tx << 0, -t_ba.z(), t_ba.y(), t_ba.z(), 0, -t_ba.x(), -t_ba.y(), t_ba.x(), 0;
  const Eigen::Matrix3d E = tx * R_ba;
  Eigen::Matrix3d Ka_inv, Kb_inv;
  Ka_inv << 1 / a.fx, 0, -a.cx / a.fx, 0, 1 / a.fy, -a.cy / a.fy, 0, 0, 1;
  Kb_inv << 1 / b.fx, 0, -b.cx / b.fx, 0, 1 / b.fy, -b.cy / b.fy, 0, 0, 1;
  return Kb_inv.transpose() * E * Ka_inv;
}

}  // namespace ugs::triangulation_internal
