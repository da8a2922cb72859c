// Which photos to match: covisible pairs chosen from the poses alone.
#pragma once

#include <vector>

#include "view_geometry.h"

namespace ugs::triangulation_internal {

struct ViewPair {
  int a = 0, b = 0;  // a < b
};

// Per view, the distance along its optical axis at which it looks at the
// scene: the median, over the other views, of where the two optical axes pass
// closest (both in front). Views whose axes never converge with another's
// (e.g. all parallel) get 10 times the median distance to the nearest other
// camera centre (1 if all centres coincide).
std::vector<double> SceneDepths(const std::vector<ViewGeometry>& views);

// Each view's `neighbours` partners, deduplicated, sorted by (a, b). A
// partner must see at least half of a 6 x 6 grid of the view's pixels lifted
// to 0.5, 1 and 2 times its scene depth; among those, the nearest viewpoints
// (smallest angle subtended at the view's scene point by the two centres)
// whose angle is at least min_angle_deg come first, then the others by
// decreasing angle.
std::vector<ViewPair> SelectPairs(const std::vector<ViewGeometry>& views, int neighbours, double min_angle_deg);

}  // namespace ugs::triangulation_internal
