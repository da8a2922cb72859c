// Scaffold-GS's visibility prefilter over the anchors (the CUDA
// filter_preprocess), private to the render library's decoder sources.
#pragma once

#include <cstdint>
#include <vector>

#include "ugs/formats/scaffold_gs.h"
#include "ugs/render/projection.h"

namespace ugs::render_internal {

// Every anchor's test, in parallel: view depth > camera.near_plane, 2D
// covariance determinant != 0, and a non-empty getRect on the 16x16 tile
// grid. *visible receives the passing indices ascending; *flags and
// *chunk_counts are working memory.
void PrefilterScaffold(const ScaffoldGsModel& model, const ProjectionCamera& camera, std::vector<uint8_t>* flags,
                       std::vector<std::size_t>* chunk_counts, std::vector<uint32_t>* visible);

}  // namespace ugs::render_internal
