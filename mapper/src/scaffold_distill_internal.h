// Internal to the distiller (scaffold_distill.h): the anchor layout built
// from the target's means, and the model initialised on it.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "ugs/formats/gaussians.h"
#include "ugs/formats/scaffold_gs.h"

namespace ugs::distill_internal {

struct AnchorLayout {
  double voxel_size = 0;
  int n_offsets = 0;
  std::vector<float> anchors;    // 3N: the members' centroids
  std::vector<float> scalings;   // 6N: [0:3] from the spread, [3:6] above the largest member scale
  std::vector<float> offsets;    // 3Nk: members exact, spare slots 0
  std::vector<int32_t> members;  // Nk: target index of slot a * k + j, -1 for a spare slot
  std::size_t split_voxels = 0;
  std::size_t means_not_exact = 0;
  double max_mean_error = 0;

  std::size_t num_anchors() const { return anchors.size() / 3; }
};

// The edge for which occupied voxels hold `members` target Gaussians on
// average (bisection in log space over the means' extent).
double ChooseVoxelSize(const GaussianCloud& target, double members);

// Voxels of voxel_size, split until none holds more than k members; every
// member gets a slot with an offset that reproduces its mean.
AnchorLayout BuildAnchorLayout(const GaussianCloud& target, double voxel_size, int k);

// The model on the layout: config as given (voxel_size set), features
// N(0, feature_sigma), PyTorch-default MLPs, rotation (1, 0, 0, 0), opacity
// logit(0.1), and num_views appearance rows N(0, 1) when A > 0. Seeded.
ScaffoldGsModel InitialModel(const AnchorLayout& layout, const ScaffoldGsConfig& config, int num_views,
                             std::uint64_t seed, double feature_sigma);

// The decoder's mean, anchor + offset * exp(s), with its float arithmetic.
float DecodedMean(float anchor, float offset, float log_scale);

}  // namespace ugs::distill_internal
