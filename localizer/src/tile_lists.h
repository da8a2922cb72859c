// Internal to ugs_render: the forward pass's project / depth-sort / tile-bin
// step, as the backward pass and the per-view information need it. It repeats
// what rasterizer.cc does (same ProjectGaussian, same (depth, index) order,
// same SH colour) so that the backward replays exactly the forward's blending
// decisions; the forward keeps its own copy until the two are merged.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "ugs/formats/gaussians.h"
#include "ugs/render/projection.h"
#include "ugs/render/rasterizer.h"

namespace ugs::render_internal {

inline constexpr int kTileSize = 16;
inline constexpr int kTilePixels = kTileSize * kTileSize;

// What blending reads of one visible Gaussian.
struct BlendGaussian {
  float mean_x, mean_y;
  float conic_a, conic_b, conic_c;
  float opacity, depth;
  float rgb[3];
  int32_t x_min, x_max, y_min, y_max;
};

// Visible Gaussians front to back in (view depth, index) order.
struct DepthSortedGaussians {
  std::vector<BlendGaussian> gaussians;
  std::vector<uint32_t> source_index;  // index in the cloud
};

// The SH degree the forward uses: the option clamped to the map's.
int UsedShDegree(const GaussianCloud& cloud, const RenderOptions& options);

// Gaussian i's colour as the forward computes it (float, direction from the
// camera centre to the mean, clamped at 0).
void ForwardColour(const GaussianCloud& cloud, std::size_t i, const ProjectionCamera& camera, int sh_degree,
                   float rgb[3]);

// Each tile's Gaussians in depth order, and the inverse: the slots (positions
// in `entries`) of each sorted Gaussian, so that per-slot partial results can
// be reduced per Gaussian in a fixed (tile) order.
struct TileLists {
  int tiles_x = 0, tiles_y = 0;
  std::vector<std::size_t> offsets;  // tile t: entries[offsets[t] .. offsets[t + 1])
  std::vector<uint32_t> entries;     // positions in DepthSortedGaussians
  std::vector<std::size_t> slot_offsets;  // sorted Gaussian s: slots[slot_offsets[s] .. slot_offsets[s + 1])
  std::vector<std::size_t> slots;
};

// One view's projected, depth-sorted, tile-binned Gaussians and the working
// memory behind them, kept across views: fresh buffers would page-fault anew
// for every view.
struct ViewLists {
  ProjectionCamera camera;
  DepthSortedGaussians sorted;
  TileLists lists;
  std::vector<ProjectedGaussian> projected;  // per cloud Gaussian
  std::vector<uint8_t> visible;
  std::vector<uint64_t> keys;
  std::vector<std::size_t> cursor;  // per tile
};

void BuildViewLists(const GaussianCloud& cloud, const PinholeCamera& camera, const Rigid3d& cam_from_world,
                    const RenderOptions& options, ViewLists* view);

}  // namespace ugs::render_internal
