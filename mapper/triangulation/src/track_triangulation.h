// One track to one 3D point: initial point from the best pair of its
// observations, multi-view DLT over the inliers, optional refinement, filters.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "view_geometry.h"

namespace ugs::triangulation_internal {

struct Observation {
  int view = 0;
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();
};

enum class TrackStatus { kKept, kTrackLength, kDepth, kAngle, kReprojection };

struct TrackFilter {
  double max_reprojection_error_px = 2;
  double min_triangulation_angle_deg = 1.5;
  int min_track_length = 2;
  std::uint64_t seed = 0;
};

struct TrackPoint {
  TrackStatus status = TrackStatus::kTrackLength;
  Eigen::Vector3d point = Eigen::Vector3d::Zero();
  std::vector<int> inliers;     // indices into the observations, ascending
  std::vector<double> errors;   // reprojection error (px) of each inlier
  double max_angle_deg = 0;     // largest angle between two inlier rays at the point
};

// Linear (DLT) triangulation from normalised image points of several views,
// in the world frame. Needs at least 2 views.
Eigen::Vector3d TriangulateDlt(const std::vector<const ViewGeometry*>& views,
                               const std::vector<Eigen::Vector2d>& normalised);

// The initial point of a track and its filters: fewer than min_track_length
// observations -> kTrackLength; otherwise every pair of observations whose
// rays subtend at least the minimum angle (a seeded sample of 66 pairs when
// there are more than 12 observations; track_id keys it) is triangulated, and
// the pair with the most inliers (in front of the camera, within the maximum
// reprojection error; ties by the smaller truncated squared error) wins: none
// with an angle -> kAngle, none in front of both -> kDepth. The DLT over its
// inliers is the point; the inliers are reclassified over all observations
// and the filters applied (kReprojection, kAngle).
TrackPoint InitialTrackPoint(const std::vector<ViewGeometry>& views, const std::vector<Observation>& observations,
                             const TrackFilter& filter, std::uint64_t track_id);

// Refines a kept point with Ceres over its inliers (Huber loss at half the
// maximum reprojection error), reclassifies the inliers over all observations
// (refining once more if they changed) and applies the filters again.
void RefineTrackPoint(const std::vector<ViewGeometry>& views, const std::vector<Observation>& observations,
                      const TrackFilter& filter, TrackPoint* point);

}  // namespace ugs::triangulation_internal
