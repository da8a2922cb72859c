#include "ugs/render/rasterizer.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <array>
#include <bit>
#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <utility>

#include "ugs/render/internal/tile_lists.h"
#include "ugs/render/splat_math.h"

namespace ugs {

std::string RenderOptions::Validate() const {
  if (!(near_plane > 0.0) || !std::isfinite(near_plane))
    return "near_plane must be positive and finite, got " + std::to_string(near_plane);
  for (int c = 0; c < 3; ++c)
    if (!std::isfinite(background[c])) return "background[" + std::to_string(c) + "] is not finite";
  if (sh_degree < -1 || sh_degree > 3)
    return "sh_degree must be -1 (the map's) or 0..3, got " + std::to_string(sh_degree);
  if (!(covariance_dilation >= 0.0f) || !std::isfinite(covariance_dilation))
    return "covariance_dilation must be >= 0 and finite, got " + std::to_string(covariance_dilation);
  if (num_threads < 0) return "num_threads must be >= 0, got " + std::to_string(num_threads);
  if (appearance_index < -1)
    return "appearance_index must be -1 (the mean embedding) or a row, got " + std::to_string(appearance_index);
  return "";
}

namespace {

using render_internal::BlendGaussian;
using render_internal::kTilePixels;
using render_internal::kTileSize;
using render_internal::ViewLists;

using Clock = std::chrono::steady_clock;
double MsSince(Clock::time_point start) {
  return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

void CheckInputs(const GaussianCloud& cloud, const PinholeCamera& camera, const RenderOptions& options,
                 const ExtraChannels& extra) {
  render_internal::CheckRenderInputs(cloud, camera, options);
  if (extra.count < 0 || (extra.count > 0 && extra.values == nullptr))
    throw std::invalid_argument("ExtraChannels: count " + std::to_string(extra.count) + " without values");
}

}  // namespace

struct Renderer::Workspace {
  ViewLists view;
  std::vector<std::size_t> tile_evaluations;
};

namespace {

// Per-pixel accumulators of one tile, stored as two half-tiles of 8 columns:
// lane = (x / 8) * 128 + y * 8 + x % 8 (tile-relative x, y). Two rows of a
// half-tile are one contiguous Float16, so a Gaussian no wider than 8
// columns blends two rows per vector operation.
struct alignas(64) TileState {
  float transmittance[kTilePixels];
  float weight_sum[kTilePixels];
  float depth_sum[kTilePixels];
  float median_depth[kTilePixels];
  float colour[3][kTilePixels];
  float contributors[kTilePixels];
  float active[kTilePixels];  // 1 until the pixel's transmittance stop; 0 off-image
  float weight[kTilePixels];  // the current Gaussian's w = alpha T (for extras)
};

constexpr int kHalfWidth = kTileSize / 2;
constexpr int kHalfPixels = kTilePixels / 2;
inline int Lane(int x, int y) { return (x / kHalfWidth) * kHalfPixels + y * kHalfWidth + x % kHalfWidth; }

// Unaligned: a two-row vector starts at any multiple of 8 floats.
template <typename F>
inline F Load(const float* p) {
  F v;
  std::memcpy(&v, p, sizeof(F));
  return v;
}
template <typename F>
inline void Store(float* p, F v) { std::memcpy(p, &v, sizeof(F)); }

// Tile-relative column and row offsets of the lanes of one vector starting
// at a half-tile row: 8 lanes cover one row, 16 lanes two rows.
template <typename I>
inline I ColumnOffsets() {
  I v{};
  for (int k = 0; k < static_cast<int>(sizeof(I) / sizeof(int32_t)); ++k) v[k] = k % kHalfWidth;
  return v;
}
template <typename I>
inline I RowOffsets() {
  I v{};
  for (int k = 0; k < static_cast<int>(sizeof(I) / sizeof(int32_t)); ++k) v[k] = k / kHalfWidth;
  return v;
}

// Blends one Gaussian into the lanes [lane0, lane0 + width(F)): columns
// x_first.. of rows y_first.. (one row for Float8, two for Float16), with
// the reference's per-pixel rule (skip below 1/255, stop before T < 1e-4),
// branch-free with masks. The caller passes rows inside the footprint only.
template <typename F, bool kWithWeights>
void BlendLanes(const BlendGaussian& g, int x_first, int y_first, TileState& s, int lane0) {
  using I = simd::IntOf<F>;
  const I lane_x = ColumnOffsets<I>() + x_first;
  const F dx = g.mean_x - __builtin_convertvector(lane_x, F);
  const F dy = g.mean_y - __builtin_convertvector(RowOffsets<I>() + y_first, F);
  const F alpha = GaussianAlpha(g.opacity, GaussianPower(g.conic_a, g.conic_b, g.conic_c, dx, dy));
  const F active = Load<F>(s.active + lane0);
  const I live = (lane_x >= g.x_min) & (lane_x <= g.x_max) & (alpha >= kMinAlpha) & (active != 0.0f);
  const F t = Load<F>(s.transmittance + lane0);
  const F next_t = t * (1.0f - alpha);
  const I stop = live & (next_t < kMinTransmittance);
  const I blend = live & ~stop;
  const F zero{};
  const F w = blend ? alpha * t : zero;
  for (int c = 0; c < 3; ++c) Store(s.colour[c] + lane0, Load<F>(s.colour[c] + lane0) + w * g.rgb[c]);
  Store(s.depth_sum + lane0, Load<F>(s.depth_sum + lane0) + w * g.depth);
  Store(s.weight_sum + lane0, Load<F>(s.weight_sum + lane0) + w);
  Store(s.contributors + lane0, Load<F>(s.contributors + lane0) + (blend ? zero + 1.0f : zero));
  const I crosses_half = blend & (t > 0.5f) & (next_t <= 0.5f);
  Store(s.median_depth + lane0, crosses_half ? zero + g.depth : Load<F>(s.median_depth + lane0));
  Store(s.transmittance + lane0, blend ? next_t : t);
  Store(s.active + lane0, stop ? zero : active);
  if constexpr (kWithWeights) Store(s.weight + lane0, w);
}

// Blends a Gaussian over its footprint in one tile: in each half-tile its
// columns [first, last] touch, two rows per Float16 and a last odd row as
// Float8. after(lane0, width) runs after each vector (the extras pass).
template <bool kWithWeights, typename After>
void BlendFootprint(const BlendGaussian& g, int x0, int y0, int first, int last, int row_begin, int row_end,
                    TileState& s, After&& after) {
  for (int half = first / kHalfWidth; half <= last / kHalfWidth; ++half) {
    const int x_first = x0 + half * kHalfWidth;
    for (int y = row_begin; y <= row_end; y += 2) {
      const int lane0 = half * kHalfPixels + (y - y0) * kHalfWidth;
      if (y < row_end) {
        BlendLanes<Float16, kWithWeights>(g, x_first, y, s, lane0);
        after(lane0, 16);
      } else {
        BlendLanes<Float8, kWithWeights>(g, x_first, y, s, lane0);
        after(lane0, 8);
      }
    }
  }
}

void AccumulateExtras(const float* values, int count, int lane0, int width, const TileState& s,
                      std::vector<float>& extra_sums) {
  for (int c = 0; c < count; ++c) {
    float* sums = &extra_sums[static_cast<std::size_t>(c) * kTilePixels];
    for (int lane = lane0; lane < lane0 + width; ++lane) sums[lane] += s.weight[lane] * values[c];
  }
}

bool AnyActive(const TileState& s) {
  Float16 any{};
  for (int lane0 = 0; lane0 < kTilePixels; lane0 += kTileSize) any += Load<Float16>(s.active + lane0);
  for (int k = 0; k < kTileSize; ++k)
    if (any[k] != 0.0f) return true;
  return false;
}

void InitTile(int width_in_image, int height_in_image, TileState& s) {
  std::fill(std::begin(s.transmittance), std::end(s.transmittance), 1.0f);
  for (float* buffer : {s.weight_sum, s.depth_sum, s.median_depth, s.colour[0], s.colour[1], s.colour[2],
                        s.contributors, s.weight, s.active})
    std::fill(buffer, buffer + kTilePixels, 0.0f);
  for (int y = 0; y < height_in_image; ++y)
    for (int x = 0; x < width_in_image; ++x) s.active[Lane(x, y)] = 1.0f;
}

void WriteTile(const TileState& s, const std::vector<float>& extra_sums, int num_extra, int x0, int y0, int x1,
               int y1, const RenderOptions& options, RenderResult& out) {
  for (int y = y0; y < y1; ++y) {
    for (int x = x0; x < x1; ++x) {
      const int lane = Lane(x - x0, y - y0);
      const std::size_t p = static_cast<std::size_t>(y) * out.width + x;
      const float t = s.transmittance[lane];
      for (int c = 0; c < 3; ++c) out.rgb[3 * p + c] = s.colour[c][lane] + t * options.background[c];
      out.alpha[p] = 1.0f - t;
      out.depth[p] = s.weight_sum[lane] > 0.0f ? s.depth_sum[lane] / s.weight_sum[lane] : 0.0f;
      out.depth_median[p] = s.median_depth[lane];
      out.n_contrib[p] = static_cast<uint32_t>(s.contributors[lane]);
      for (int c = 0; c < num_extra; ++c)
        out.extra[p * num_extra + c] = extra_sums[static_cast<std::size_t>(c) * kTilePixels + lane];
    }
  }
}

// How many Gaussians are blended between checks for a fully stopped tile.
constexpr std::size_t kStopCheckInterval = 16;

struct TileJob {
  const std::vector<BlendGaussian>& sorted;
  const std::vector<uint32_t>& source_index;
  const std::size_t* list_begin;  // &lists.offsets[tile]
  const std::vector<uint32_t>& entries;
  const ExtraChannels& extra;
  const RenderOptions& options;
};

// Blends tile (tx, ty); returns the number of Gaussian-pixel evaluations
// (pixels inside a Gaussian's footprint whose alpha was computed).
std::size_t BlendTile(const TileJob& job, int tx, int ty, RenderResult& out) {
  const int x0 = tx * kTileSize, y0 = ty * kTileSize;
  const int x1 = std::min(x0 + kTileSize, out.width), y1 = std::min(y0 + kTileSize, out.height);
  const int num_extra = job.extra.count;
  TileState s;
  InitTile(x1 - x0, y1 - y0, s);
  std::vector<float> extra_sums(static_cast<std::size_t>(num_extra) * kTilePixels, 0.0f);

  std::size_t evaluations = 0;
  const std::size_t begin = job.list_begin[0], end = job.list_begin[1];
  for (std::size_t e = begin; e < end; ++e) {
    if ((e - begin) % kStopCheckInterval == kStopCheckInterval - 1 && !AnyActive(s)) break;
    const uint32_t index = job.entries[e];
    const BlendGaussian& g = job.sorted[index];
    const int row_begin = std::max(g.y_min, y0), row_end = std::min(g.y_max, y1 - 1);
    const int first = std::max(g.x_min, x0) - x0, last = std::min(g.x_max, x1 - 1) - x0;
    evaluations += static_cast<std::size_t>(last - first + 1) * (row_end - row_begin + 1);
    if (num_extra == 0) {
      BlendFootprint<false>(g, x0, y0, first, last, row_begin, row_end, s, [](int, int) {});
      continue;
    }
    const float* values = job.extra.values + static_cast<std::size_t>(job.source_index[index]) * num_extra;
    BlendFootprint<true>(g, x0, y0, first, last, row_begin, row_end, s, [&](int lane0, int width) {
      AccumulateExtras(values, num_extra, lane0, width, s, extra_sums);
    });
  }
  WriteTile(s, extra_sums, num_extra, x0, y0, x1, y1, job.options, out);
  return evaluations;
}

// Sizes the buffers; every pixel is then written by its tile.
void PrepareResult(int width, int height, int num_extra, RenderResult& result) {
  result.width = width;
  result.height = height;
  const std::size_t pixels = static_cast<std::size_t>(width) * height;
  result.rgb.resize(3 * pixels);
  result.alpha.resize(pixels);
  result.depth.resize(pixels);
  result.depth_median.resize(pixels);
  result.n_contrib.resize(pixels);
  result.num_extra = num_extra;
  result.extra.resize(static_cast<std::size_t>(num_extra) * pixels);
}

}  // namespace

Renderer::Renderer() : workspace_(std::make_unique<Workspace>()) {}
Renderer::~Renderer() = default;
Renderer::Renderer(Renderer&&) noexcept = default;
Renderer& Renderer::operator=(Renderer&&) noexcept = default;

void Renderer::Render(const GaussianCloud& cloud, const PinholeCamera& camera, const Rigid3d& cam_from_world,
                      const RenderOptions& options, const ExtraChannels& extra, RenderResult* result,
                      RenderSummary* summary) {
  CheckInputs(cloud, camera, options, extra);
  RenderSummary local_summary;
  RenderSummary& out = summary ? *summary : local_summary;
  Workspace& w = *workspace_;
  const auto run = [&] {
    const auto start = Clock::now();
    render_internal::BuildViewLists(cloud, camera, cam_from_world, options, /*with_slots=*/false, &w.view);
    out.preprocess_ms = MsSince(start);  // projection, sort and binning

    const auto blend_start = Clock::now();
    PrepareResult(camera.width, camera.height, extra.count, *result);
    const render_internal::TileLists& lists = w.view.lists;
    const int num_tiles = lists.tiles_x * lists.tiles_y;
    w.tile_evaluations.assign(num_tiles, 0);
    tbb::parallel_for(0, num_tiles, [&](int t) {
      const TileJob job{w.view.sorted.gaussians, w.view.sorted.source_index, &lists.offsets[t], lists.entries,
                        extra, options};
      w.tile_evaluations[t] = BlendTile(job, t % lists.tiles_x, t / lists.tiles_x, *result);
    });
    out.blend_ms = MsSince(blend_start);
    out.total_ms = MsSince(start);
  };
  if (options.num_threads == 0) {
    run();
  } else {
    tbb::task_arena arena(options.num_threads);
    arena.execute(run);
  }
  out.num_gaussians = cloud.size();
  out.num_visible = w.view.sorted.gaussians.size();
  out.num_tile_intersections = w.view.lists.entries.size();
  out.num_evaluations = 0;
  for (std::size_t e : w.tile_evaluations) out.num_evaluations += e;
  out.peak_scratch_bytes = w.view.Bytes() + w.tile_evaluations.capacity() * sizeof(std::size_t);
}

RenderResult Render(const GaussianCloud& cloud, const PinholeCamera& camera, const Rigid3d& cam_from_world,
                    const RenderOptions& options, const ExtraChannels& extra, RenderSummary* summary) {
  RenderResult result;
  Renderer().Render(cloud, camera, cam_from_world, options, extra, &result, summary);
  return result;
}

}  // namespace ugs
