// Internal to the trainer: the mean squared distance of each point to its
// 3 nearest other points (simple-knn's distCUDA2, which the reference uses
// for the initial scales), exact, over a uniform hash grid. Written here
// rather than taken from a package: OpenCV's FLANN index is approximate and
// its randomised trees are not reproducible by seed; FAISS is a heavy
// dependency for one exact 3-NN query over tens of thousands of points.
#pragma once

#include <Eigen/Core>
#include <vector>

namespace ugs::training_internal {

// For each point, the mean of the squared distances to its (up to) 3 nearest
// neighbours (0 for a lone point). Deterministic.
std::vector<double> MeanSquaredKnnDistance(const std::vector<Eigen::Vector3d>& points);

}  // namespace ugs::training_internal
