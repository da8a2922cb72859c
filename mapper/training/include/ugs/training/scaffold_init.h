// A new Scaffold-GS model from initial points (the reference's
// create_from_pcd, scaffold-gs.md section 2.2): anchors on the voxel grid the
// points occupy, offsets and features 0, six log-scales log(sqrt(mean squared
// distance to the 3 nearest anchors)), PyTorch-default MLPs.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "ugs/formats/scaffold_gs.h"

namespace ugs {

struct ScaffoldInitOptions {
  // config.voxel_size > 0: the anchor grid's edge in world units. 0: chosen
  // from the points, voxel_factor times the median over points of
  // sqrt(mean squared distance to the 3 nearest points). (The reference's
  // automatic size is that median without the square root, in squared
  // units: a divergence, named in docs/training.md.)
  ScaffoldGsConfig config;
  double voxel_factor = 1.0;
  std::uint64_t seed = 0;

  std::string Validate() const;
};

struct ScaffoldInitSummary {
  std::size_t num_points = 0, num_anchors = 0;
  double voxel_size = 0;
  bool voxel_size_automatic = false;
};

// Throws std::invalid_argument on invalid options, no points, or a
// non-finite point (naming its index).
ScaffoldGsModel InitialScaffoldModel(const std::vector<Eigen::Vector3d>& points_in_world,
                                     const ScaffoldInitOptions& options, int num_views,
                                     ScaffoldInitSummary* summary = nullptr);

}  // namespace ugs
