// Ceres refinement of one 3D point against its observations, poses fixed.
#pragma once

#include <Eigen/Core>
#include <vector>

#include "view_geometry.h"

namespace ugs::triangulation_internal {

struct PointObservation {
  const ViewGeometry* view = nullptr;
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();
};

// Minimises the sum of Huber(reprojection error in pixels, huber_px) over
// the observations, starting from *point (updated in place). Returns false
// (leaving *point unchanged) when Ceres reports no usable solution.
bool RefinePoint(const std::vector<PointObservation>& observations, double huber_px, Eigen::Vector3d* point);

}  // namespace ugs::triangulation_internal
