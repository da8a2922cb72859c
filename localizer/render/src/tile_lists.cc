#include "ugs/render/internal/tile_lists.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <utility>

#include "ugs/render/spherical_harmonics.h"
#include "ugs/render/splat_math.h"

namespace ugs::render_internal {

void CheckRenderInputs(const GaussianCloud& cloud, const PinholeCamera& camera, const RenderOptions& options) {
  if (std::string error = options.Validate(); !error.empty())
    throw std::invalid_argument("RenderOptions: " + error);
  if (std::string error = camera.Validate(); !error.empty()) throw std::invalid_argument("camera: " + error);
  const std::size_t n = cloud.size();
  const std::size_t k = static_cast<std::size_t>(cloud.num_sh_coefficients());
  if (cloud.sh_degree < 0 || cloud.sh_degree > 3 || cloud.means.size() != 3 * n ||
      cloud.log_scales.size() != 3 * n || cloud.rotations.size() != 4 * n || cloud.sh.size() != 3 * k * n)
    throw std::invalid_argument("GaussianCloud: inconsistent array sizes or SH degree");
  if (n >= std::numeric_limits<uint32_t>::max())
    throw std::invalid_argument("GaussianCloud: 2^32 Gaussians or more");
}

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

std::size_t ViewLists::Bytes() const {
  const auto bytes = [](const auto& v) { return v.capacity() * sizeof(v[0]); };
  return bytes(staging) + bytes(visible) + bytes(depth_keys) + bytes(order) + bytes(keys_tmp) + bytes(order_tmp) +
         bytes(chunk_counts) + bytes(sorted.gaussians) + bytes(sorted.source_index) + bytes(lists.offsets) +
         bytes(lists.entries) + bytes(lists.slot_offsets) + bytes(lists.slots);
}

namespace {

// Stable LSD radix sort of values by 32-bit keys, 8 bits a pass, skipping
// passes whose digit is the same for every key. Positive float depths order
// like their IEEE bits; stability keeps equal depths in index order, so the
// order is total and deterministic. (Linear time: a comparison sort of the
// visible Gaussians cost more than projecting them.)
void RadixSortByKey(std::vector<uint32_t>& keys, std::vector<uint32_t>& values, std::vector<uint32_t>& keys_tmp,
                    std::vector<uint32_t>& values_tmp) {
  const std::size_t n = keys.size();
  keys_tmp.resize(n);
  values_tmp.resize(n);
  std::array<std::array<std::size_t, 256>, 4> histograms{};
  for (uint32_t key : keys)
    for (int pass = 0; pass < 4; ++pass) ++histograms[pass][(key >> (8 * pass)) & 0xff];
  for (int pass = 0; pass < 4; ++pass) {
    std::array<std::size_t, 256>& histogram = histograms[pass];
    if (std::any_of(histogram.begin(), histogram.end(), [n](std::size_t c) { return c == n; })) continue;
    std::size_t total = 0;
    for (std::size_t& count : histogram) total += std::exchange(count, total);
    for (std::size_t i = 0; i < n; ++i) {
      const std::size_t slot = histogram[(keys[i] >> (8 * pass)) & 0xff]++;
      keys_tmp[slot] = keys[i];
      values_tmp[slot] = values[i];
    }
    keys.swap(keys_tmp);
    values.swap(values_tmp);
  }
}

// Clips g's footprint square to the box outside which blending computes
// alpha < 1/255 at every pixel centre. Those pixels are skipped by blending
// anyway, so no pixel changes, but the tiles, rows and lanes the Gaussian
// never reaches are not visited: with 3DGS' initial opacity 0.1 the box is
// 2.55 sigma wide where the square is 3 lambda_max^(1/2), and elongated
// Gaussians lose the square's empty corners. alpha >= 1/255 needs
// d^T C d <= 2 ln(o 255) = level for the float conic C blending evaluates,
// whose extent along x is (level C_yy / det C)^(1/2). The margins cover the
// float evaluation of the power (relative rounding of its terms, at most
// level * condition in size), of dx = mean - x and of exp; a Gaussian that
// reaches no pixel keeps its sorted position with an empty box.
void ClipToAlphaBox(BlendGaussian* g) {
  const double a = g->conic_a, b = g->conic_b, c = g->conic_c;
  const double det = a * c - b * b;  // exact products of floats
  if (!(a > 0.0 && c > 0.0 && det > 0.0 && std::isfinite(a * c))) return;
  const double level = 2.0 * std::log(static_cast<double>(g->opacity) / kMinAlpha);
  if (!(level >= 0.0)) {  // opacity < 1/255: alpha < 1/255 everywhere
    g->x_max = g->x_min - 1;
    g->y_max = g->y_min - 1;
    return;
  }
  const double condition = a * c / det;
  const double padded = level * (1.0 + 1e-4 * condition) + 1e-2;
  const auto clip = [&](double mean, double half, int32_t* lo, int32_t* hi) {
    half += 1e-3 + 1e-6 * std::abs(mean);
    const double first = std::ceil(mean - half), last = std::floor(mean + half);
    if (first > *lo) *lo = first > *hi ? *hi + 1 : static_cast<int32_t>(first);
    if (last < *hi) *hi = last < *lo ? *lo - 1 : static_cast<int32_t>(last);
  };
  clip(g->mean_x, std::sqrt(padded * c / det), &g->x_min, &g->x_max);
  clip(g->mean_y, std::sqrt(padded * a / det), &g->y_min, &g->y_max);
}

bool IsEmptyBox(const BlendGaussian& g) { return g.x_min > g.x_max || g.y_min > g.y_max; }

// Projects every Gaussian, then keeps the visible ones sorted front to back.
void ProjectAndSort(const GaussianCloud& cloud, const RenderOptions& options, ViewLists* view) {
  const std::size_t n = cloud.size();
  const int sh_degree = UsedShDegree(cloud, options);
  view->staging.resize(n);
  view->visible.resize(n);
  // The colour is evaluated here, reading the cloud in order, so that the
  // depth-ordered gather below reads one record per Gaussian, not three.
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 4096), [&](const auto& range) {
    for (std::size_t i = range.begin(); i != range.end(); ++i) {
      ProjectedGaussian p;
      view->visible[i] = ProjectGaussian(cloud, i, view->camera, options, &p);
      if (!view->visible[i]) continue;
      BlendGaussian& g = view->staging[i];
      g = {p.mean_x, p.mean_y, p.conic_a, p.conic_b, p.conic_c, p.opacity, p.depth, {0, 0, 0},
           p.x_min, p.x_max, p.y_min, p.y_max};
      ClipToAlphaBox(&g);
      ForwardColour(cloud, i, view->camera, sh_degree, g.rgb);
    }
  });

  view->depth_keys.clear();
  view->order.clear();
  for (std::size_t i = 0; i < n; ++i) {
    if (!view->visible[i]) continue;
    view->depth_keys.push_back(std::bit_cast<uint32_t>(view->staging[i].depth));
    view->order.push_back(static_cast<uint32_t>(i));
  }
  RadixSortByKey(view->depth_keys, view->order, view->keys_tmp, view->order_tmp);

  DepthSortedGaussians& sorted = view->sorted;
  sorted.gaussians.resize(view->order.size());
  sorted.source_index.assign(view->order.begin(), view->order.end());
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, view->order.size(), 4096), [&](const auto& range) {
    for (std::size_t s = range.begin(); s != range.end(); ++s) sorted.gaussians[s] = view->staging[view->order[s]];
  });
}

template <typename Fn>
void ForEachTile(const BlendGaussian& g, int tiles_x, Fn&& fn) {
  if (IsEmptyBox(g)) return;
  for (int ty = g.y_min / kTileSize; ty <= g.y_max / kTileSize; ++ty)
    for (int tx = g.x_min / kTileSize; tx <= g.x_max / kTileSize; ++tx)
      fn(static_cast<std::size_t>(ty) * tiles_x + tx);
}

// Buckets the depth-sorted Gaussians into tiles. The sorted list is cut into
// a fixed number of chunks (independent of the thread count); each chunk
// counts, a prefix sum gives each (tile, chunk) its slots, and each chunk
// writes its own: every tile list comes out in depth order, identical for
// any number of threads, without a per-tile sort.
void BinIntoTiles(int width, int height, ViewLists* view) {
  const std::vector<BlendGaussian>& gaussians = view->sorted.gaussians;
  TileLists& lists = view->lists;
  lists.tiles_x = (width + kTileSize - 1) / kTileSize;
  lists.tiles_y = (height + kTileSize - 1) / kTileSize;
  const std::size_t num_tiles = static_cast<std::size_t>(lists.tiles_x) * lists.tiles_y;
  const std::size_t n = gaussians.size();
  const std::size_t num_chunks = std::clamp<std::size_t>(n / 4096, 1, 32);
  const auto chunk_begin = [&](std::size_t c) { return n * c / num_chunks; };

  std::vector<std::size_t>& counts = view->chunk_counts;
  counts.assign(num_chunks * num_tiles, 0);
  tbb::parallel_for(std::size_t{0}, num_chunks, [&](std::size_t c) {
    std::size_t* chunk = &counts[c * num_tiles];
    for (std::size_t s = chunk_begin(c); s < chunk_begin(c + 1); ++s)
      ForEachTile(gaussians[s], lists.tiles_x, [&](std::size_t t) { ++chunk[t]; });
  });
  // Exclusive prefix over (tile, chunk): counts become write cursors.
  lists.offsets.resize(num_tiles + 1);
  std::size_t total = 0;
  for (std::size_t t = 0; t < num_tiles; ++t) {
    lists.offsets[t] = total;
    for (std::size_t c = 0; c < num_chunks; ++c) total += std::exchange(counts[c * num_tiles + t], total);
  }
  lists.offsets[num_tiles] = total;
  lists.entries.resize(total);
  tbb::parallel_for(std::size_t{0}, num_chunks, [&](std::size_t c) {
    std::size_t* cursor = &counts[c * num_tiles];
    for (std::size_t s = chunk_begin(c); s < chunk_begin(c + 1); ++s)
      ForEachTile(gaussians[s], lists.tiles_x,
                  [&](std::size_t t) { lists.entries[cursor[t]++] = static_cast<uint32_t>(s); });
  });
}

// The inverse of the tile lists: each sorted Gaussian's positions in
// `entries`, in tile order (a serial pass over the entries keeps it fixed).
void BuildSlots(ViewLists* view) {
  TileLists& lists = view->lists;
  const std::vector<BlendGaussian>& gaussians = view->sorted.gaussians;
  lists.slot_offsets.assign(gaussians.size() + 1, 0);
  for (std::size_t s = 0; s < gaussians.size(); ++s) {
    std::size_t count = 0;
    ForEachTile(gaussians[s], lists.tiles_x, [&](std::size_t) { ++count; });
    lists.slot_offsets[s + 1] = lists.slot_offsets[s] + count;
  }
  lists.slots.resize(lists.entries.size());
  std::vector<std::size_t>& cursor = view->chunk_counts;  // reused: binning is done
  cursor.assign(lists.slot_offsets.begin(), lists.slot_offsets.end() - 1);
  for (std::size_t e = 0; e < lists.entries.size(); ++e) lists.slots[cursor[lists.entries[e]]++] = e;
}

}  // namespace

void BuildViewLists(const GaussianCloud& cloud, const PinholeCamera& camera, const Rigid3d& cam_from_world,
                    const RenderOptions& options, bool with_slots, ViewLists* view) {
  view->camera = MakeProjectionCamera(camera, cam_from_world, options.near_plane);
  ProjectAndSort(cloud, options, view);
  BinIntoTiles(camera.width, camera.height, view);
  if (with_slots) BuildSlots(view);
}

}  // namespace ugs::render_internal
