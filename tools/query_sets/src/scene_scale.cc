#include "ugs/query_sets/scene_scale.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "ugs/eval/numpy_median.h"

namespace ugs {

CameraToObject EstimateCameraToObject(const std::vector<Rigid3d>& cam_from_world) {
  if (cam_from_world.size() < 2)
    throw std::invalid_argument("camera-to-object distance: needs at least 2 cameras, got " +
                                std::to_string(cam_from_world.size()));
  // sum_i (I - a_i a_i^T) x = sum_i (I - a_i a_i^T) c_i, a_i the optical axis.
  Eigen::Matrix3d normal = Eigen::Matrix3d::Zero();
  Eigen::Vector3d rhs = Eigen::Vector3d::Zero();
  std::vector<Eigen::Vector3d> centres, axes;
  for (const Rigid3d& pose : cam_from_world) {
    const Eigen::Matrix3d world_from_cam_rotation = pose.rotation.toRotationMatrix().transpose();
    const Eigen::Vector3d centre = -(world_from_cam_rotation * pose.translation);
    const Eigen::Vector3d axis = world_from_cam_rotation.col(2).normalized();
    const Eigen::Matrix3d projector = Eigen::Matrix3d::Identity() - axis * axis.transpose();
    normal += projector;
    rhs += projector * centre;
    centres.push_back(centre);
    axes.push_back(axis);
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eigen(normal);
  // All axes parallel: the normal matrix loses rank along them.
  if (eigen.eigenvalues()(0) < 1e-3 * eigen.eigenvalues()(2))
    throw std::invalid_argument("camera-to-object distance: the cameras' optical axes are (nearly) parallel");
  CameraToObject out;
  out.point_in_world = normal.ldlt().solve(rhs);
  out.cameras = centres.size();
  std::vector<double> distances;
  std::size_t in_front = 0;
  for (std::size_t i = 0; i < centres.size(); ++i) {
    distances.push_back((out.point_in_world - centres[i]).norm());
    in_front += axes[i].dot(out.point_in_world - centres[i]) > 0;
  }
  out.fraction_in_front = double(in_front) / centres.size();
  if (out.fraction_in_front < 0.5)
    throw std::invalid_argument("camera-to-object distance: the point nearest the optical axes is behind most "
                                "cameras (the capture does not look at one place)");
  out.median_distance = NumpyMedian(distances);
  return out;
}

PriorScaleToScene ScalePriorsToScene(const PriorErrorDistribution& distribution,
                                     const std::vector<Rigid3d>& scene_cam_from_world) {
  if (distribution.errors.empty()) throw std::invalid_argument("scale to scene: the prior distribution is empty");
  if (distribution.sources.empty() || distribution.source_of_error.size() != distribution.errors.size())
    throw std::invalid_argument("scale to scene: the prior errors come from no pose files with ground-truth cameras "
                                "(synthetic errors?), so their scenes' distance is unknown");
  PriorScaleToScene out;
  std::vector<double> source_distance;
  for (const PriorSource& source : distribution.sources) {
    if (source.truth_path.empty())
      throw std::invalid_argument("scale to scene: " + source.prior_path +
                                  " has no ground-truth cameras to measure its scene's distance (" +
                                  source.dataset + ")");
    std::vector<Rigid3d> cameras;
    for (const PoseLine& line : ReadPoseLines(source.truth_path)) cameras.push_back(line.cam_from_world);
    const CameraToObject estimate = EstimateCameraToObject(cameras);
    source_distance.push_back(estimate.median_distance);
    out.dataset_distances.push_back({source.scene, estimate.median_distance, estimate.cameras});
  }
  std::vector<double> relative, absolute;
  for (std::size_t i = 0; i < distribution.errors.size(); ++i) {
    const double e = distribution.errors[i].translation_m;
    relative.push_back(e / source_distance[distribution.source_of_error[i]]);
    absolute.push_back(e);
  }
  out.dataset_relative_error = NumpyMedian(relative);
  out.dataset_median_error_m = NumpyMedian(absolute);
  out.scene_distance = EstimateCameraToObject(scene_cam_from_world).median_distance;
  if (!(out.dataset_median_error_m > 0))
    throw std::invalid_argument("scale to scene: the distribution's median translation error is 0");
  out.scale = out.dataset_relative_error * out.scene_distance / out.dataset_median_error_m;
  return out;
}

}  // namespace ugs
