// Checks of the triangulator's input.
#pragma once

#include <vector>

#include "ugs/triangulation/triangulation.h"

namespace ugs::triangulation_internal {

// Throws std::invalid_argument naming the view index and the field: fewer
// than 2 views, an invalid or distorted camera, a non-finite pose, a null or
// malformed image, an image or mask whose size differs from the camera's.
void CheckViews(const std::vector<TriangulationView>& views);

}  // namespace ugs::triangulation_internal
