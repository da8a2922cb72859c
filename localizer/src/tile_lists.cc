#include "tile_lists.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>

#include <algorithm>
#include <bit>
#include <cmath>

#include "ugs/render/spherical_harmonics.h"

namespace ugs::render_internal {

int UsedShDegree(const GaussianCloud& cloud, const RenderOptions& options) {
  return options.sh_degree < 0 ? cloud.sh_degree : std::min(options.sh_degree, cloud.sh_degree);
}

void ForwardColour(const GaussianCloud& cloud, std::size_t i, const ProjectionCamera& camera, int sh_degree,
                   float rgb[3]) {
  const float* m = &cloud.means[3 * i];
  float dir[3] = {m[0] - camera.centre[0], m[1] - camera.centre[1], m[2] - camera.centre[2]};
  const float norm = std::sqrt(dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2]);
  for (float& d : dir) d /= norm;
  EvaluateShColour(&cloud.sh[i * cloud.num_sh_coefficients() * 3], sh_degree, dir, rgb);
}

namespace {

// Fills view->sorted with the visible Gaussians in (depth, index) order.
void ProjectAndSort(const GaussianCloud& cloud, const RenderOptions& options, ViewLists* view) {
  const std::size_t n = cloud.size();
  view->projected.resize(n);
  view->visible.resize(n);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 4096), [&](const auto& range) {
    for (std::size_t i = range.begin(); i != range.end(); ++i)
      view->visible[i] = ProjectGaussian(cloud, i, view->camera, options, &view->projected[i]);
  });

  // (depth bits, index): depth > 0, so its IEEE bits order like the value and
  // the index makes the order total, as in the forward.
  std::vector<uint64_t>& keys = view->keys;
  keys.clear();
  for (std::size_t i = 0; i < n; ++i)
    if (view->visible[i])
      keys.push_back((static_cast<uint64_t>(std::bit_cast<uint32_t>(view->projected[i].depth)) << 32) | i);
  tbb::parallel_sort(keys.begin(), keys.end());

  const int sh_degree = UsedShDegree(cloud, options);
  DepthSortedGaussians& sorted = view->sorted;
  sorted.gaussians.resize(keys.size());
  sorted.source_index.resize(keys.size());
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, keys.size(), 2048), [&](const auto& range) {
    for (std::size_t s = range.begin(); s != range.end(); ++s) {
      const uint32_t i = static_cast<uint32_t>(keys[s] & 0xffffffffu);
      const ProjectedGaussian& p = view->projected[i];
      BlendGaussian& g = sorted.gaussians[s];
      g = {p.mean_x, p.mean_y, p.conic_a, p.conic_b, p.conic_c, p.opacity, p.depth, {0, 0, 0},
           p.x_min, p.x_max, p.y_min, p.y_max};
      ForwardColour(cloud, i, view->camera, sh_degree, g.rgb);
      sorted.source_index[s] = i;
    }
  });
}

// Serial: a counting pass and a filling pass over the depth-sorted list, so
// every tile list comes out in depth order, and every Gaussian's slots in
// (tile row, tile column) order.
void BinIntoTiles(int width, int height, ViewLists* view) {
  const std::vector<BlendGaussian>& gaussians = view->sorted.gaussians;
  TileLists& lists = view->lists;
  lists.tiles_x = (width + kTileSize - 1) / kTileSize;
  lists.tiles_y = (height + kTileSize - 1) / kTileSize;
  const std::size_t num_tiles = static_cast<std::size_t>(lists.tiles_x) * lists.tiles_y;
  const auto for_each_tile = [&](const BlendGaussian& g, auto&& fn) {
    for (int ty = g.y_min / kTileSize; ty <= g.y_max / kTileSize; ++ty)
      for (int tx = g.x_min / kTileSize; tx <= g.x_max / kTileSize; ++tx)
        fn(static_cast<std::size_t>(ty) * lists.tiles_x + tx);
  };

  std::vector<std::size_t>& cursor = view->cursor;
  cursor.assign(num_tiles, 0);
  lists.slot_offsets.resize(gaussians.size() + 1);
  lists.slot_offsets[0] = 0;
  for (std::size_t s = 0; s < gaussians.size(); ++s) {
    std::size_t count = 0;
    for_each_tile(gaussians[s], [&](std::size_t t) { ++cursor[t], ++count; });
    lists.slot_offsets[s + 1] = lists.slot_offsets[s] + count;
  }
  lists.offsets.resize(num_tiles + 1);
  lists.offsets[0] = 0;
  for (std::size_t t = 0; t < num_tiles; ++t) {
    lists.offsets[t + 1] = lists.offsets[t] + cursor[t];
    cursor[t] = lists.offsets[t];
  }
  lists.entries.resize(lists.offsets[num_tiles]);
  lists.slots.resize(lists.offsets[num_tiles]);
  for (std::size_t s = 0; s < gaussians.size(); ++s) {
    std::size_t k = lists.slot_offsets[s];
    for_each_tile(gaussians[s], [&](std::size_t t) {
      lists.entries[cursor[t]] = static_cast<uint32_t>(s);
      lists.slots[k++] = cursor[t]++;
    });
  }
}

}  // namespace

void BuildViewLists(const GaussianCloud& cloud, const PinholeCamera& camera, const Rigid3d& cam_from_world,
                    const RenderOptions& options, ViewLists* view) {
  view->camera = MakeProjectionCamera(camera, cam_from_world, options.near_plane);
  ProjectAndSort(cloud, options, view);
  BinIntoTiles(camera.width, camera.height, view);
}

}  // namespace ugs::render_internal
