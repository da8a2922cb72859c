// How far a capture's cameras stand from what they look at, and the scale
// that carries a prior dataset's translation errors to another scene at the
// same size relative to that distance (docs/queries.md, "Priors for another
// scene's size"). A scene in arbitrary units (COLMAP's, as fox's) then gets
// priors as far off, relative to its size, as the dataset's.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <string>
#include <vector>

#include "ugs/query_sets/prior_errors.h"
#include "ugs/formats/pose.h"

namespace ugs {

// The point nearest all the cameras' optical axes (least squares over the
// perpendicular distances) and the median distance of the camera centres to
// it: for a capture that looks at an object or into a room from around it,
// the distance at which the cameras see what they look at. Throws
// std::invalid_argument with fewer than 2 cameras, axes (nearly) parallel,
// or a point behind most cameras.
struct CameraToObject {
  Eigen::Vector3d point_in_world = Eigen::Vector3d::Zero();
  double median_distance = 0;  // world units
  std::size_t cameras = 0;
  double fraction_in_front = 0;  // cameras with the point in front of them
};
CameraToObject EstimateCameraToObject(const std::vector<Rigid3d>& cam_from_world);

struct PriorScaleToScene {
  // Multiply the drawn translation errors by this (metres -> scene units).
  double scale = 0;
  double scene_distance = 0;  // the scene's median camera-to-object distance (its units)
  // Over the dataset's priors: median of translation error / the distance
  // of its own scene, and the median translation error (m).
  double dataset_relative_error = 0;
  double dataset_median_error_m = 0;
  struct SceneDistance {
    std::string scene;
    double distance_m = 0;
    std::size_t cameras = 0;
  };
  std::vector<SceneDistance> dataset_distances;  // per scene of the dataset
};

// The scale s with median(s * e_i) / d_scene = median(e_i / d_source(i)):
// e_i the distribution's translation errors, d_source(i) the camera-to-object
// distance of the test cameras of the scene error i came from (their pseudo
// ground truth), d_scene that of scene_cam_from_world. Throws
// std::invalid_argument when the distribution has no ground-truth cameras
// (Cambridge), FormatError on a malformed pose file.
PriorScaleToScene ScalePriorsToScene(const PriorErrorDistribution& distribution,
                                     const std::vector<Rigid3d>& scene_cam_from_world);

}  // namespace ugs
