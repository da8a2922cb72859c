// Shared by the bench commands.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cstdlib>
#include <string>
#include <utility>
#include <vector>

#include "ugs/formats/gaussians.h"

namespace ugs::tools {

// The real data folder: $UGS_SHARED_DATA, else the configured default.
inline std::string SharedDataDir() {
  if (const char* env = std::getenv("UGS_SHARED_DATA")) return env;
  return UGS_SHARED_DATA_DIR;
}

// Centre and diagonal of the box between the 5th and 95th percentiles of the
// means: a splat's extent without its stray far-away Gaussians.
inline std::pair<Eigen::Vector3d, double> RobustCentreAndExtent(const GaussianCloud& cloud) {
  Eigen::Vector3d lo = Eigen::Vector3d::Zero(), hi = Eigen::Vector3d::Zero();
  std::vector<double> coordinate(cloud.size());
  for (int c = 0; c < 3 && !coordinate.empty(); ++c) {
    for (std::size_t i = 0; i < cloud.size(); ++i) coordinate[i] = cloud.means[3 * i + c];
    std::sort(coordinate.begin(), coordinate.end());
    lo[c] = coordinate[static_cast<std::size_t>(0.05 * (coordinate.size() - 1) + 0.5)];
    hi[c] = coordinate[static_cast<std::size_t>(0.95 * (coordinate.size() - 1) + 0.5)];
  }
  return {0.5 * (lo + hi), (hi - lo).norm()};
}

}  // namespace ugs::tools
