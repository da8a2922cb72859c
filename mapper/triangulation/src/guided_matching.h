// Feature matching between two posed photos, guided by the epipolar geometry
// of their known relative pose.
#pragma once

#include <Eigen/Core>
#include <vector>

#include "ugs/match/features.h"

namespace ugs::triangulation_internal {

// Mutual nearest neighbours with Lowe's ratio test among the candidates: the
// feature pairs (i in a, j in b) whose keypoints lie within max_epipolar_px
// of each other's epipolar line (x_b^T F x_a = 0). Descriptors must be unit
// L2 (SIFT and RootSIFT are), and a match's descriptors at most 0.7 apart.
// Returns the matches sorted by i; ties in distance go to the lower index, so
// the result does not depend on threading.
struct GuidedMatch {
  int i = 0, j = 0;
  float distance = 0;  // L2 between the descriptors
};
std::vector<GuidedMatch> MatchGuided(const Features& a, const Features& b, const Eigen::Matrix3d& F,
                                             double max_epipolar_px, double ratio);

}  // namespace ugs::triangulation_internal
