// Internal to ugs_render: the project / depth-sort / tile-bin step that the
// forward rasterizer, the backward pass and the per-view information share,
// so that all three take exactly the same blending decisions.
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
  // The footprint square (ProjectedGaussian) clipped to where alpha can reach
  // 1/255 (tile_lists.cc, ClipToAlphaBox): pixels [x_min, x_max] x [y_min,
  // y_max], inclusive; empty (min > max) when it reaches no pixel.
  int32_t x_min, x_max, y_min, y_max;
};

// Visible Gaussians front to back in (view depth, index) order.
struct DepthSortedGaussians {
  std::vector<BlendGaussian> gaussians;
  std::vector<uint32_t> source_index;  // index in the cloud
};

// Throws std::invalid_argument naming what is wrong with the options, the
// camera or the cloud's arrays.
void CheckRenderInputs(const GaussianCloud& cloud, const PinholeCamera& camera, const RenderOptions& options);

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
  std::vector<BlendGaussian> staging;  // per cloud Gaussian, valid where visible
  std::vector<uint8_t> visible;
  std::vector<uint32_t> depth_keys, order, keys_tmp, order_tmp;
  std::vector<std::size_t> chunk_counts;  // [binning chunk][tile]

  // Bytes of working memory held.
  std::size_t Bytes() const;
};

// Projects, sorts and bins one view; with_slots also fills lists.slot_offsets
// and lists.slots (the backward needs them, the forward does not).
void BuildViewLists(const GaussianCloud& cloud, const PinholeCamera& camera, const Rigid3d& cam_from_world,
                    const RenderOptions& options, bool with_slots, ViewLists* view);

}  // namespace ugs::render_internal
