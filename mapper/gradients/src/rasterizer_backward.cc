#include "ugs/gradients/rasterizer_backward.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <immintrin.h>

#include <algorithm>
#include <cstring>
#include <limits>
#include <memory>
#include <stdexcept>
#include <string>

#include "ugs/render/internal/tile_lists.h"
#include "ugs/render/splat_math.h"

namespace ugs {
namespace {

using render_internal::BlendGaussian;
using render_internal::DepthSortedGaussians;
using render_internal::kTilePixels;
using render_internal::kTileSize;
using render_internal::TileLists;
using render_internal::ViewLists;

// Features composited per pixel, sum_i w_i f_i (+ T_final * background):
// colour, the depth sum sum(w z) and the weight sum sum(w) (f = 1), whose
// derivative is also that of alpha = 1 - T_final. The first four need the
// composite of what lies behind; the last has it in closed form.
enum Feature : int { kFeatureRed, kFeatureGreen, kFeatureBlue, kFeatureDepth, kFeatureOne, kNumFeatures };
inline constexpr int kNumBehindFeatures = kFeatureOne;

// The per-Gaussian derivatives of alpha the sweep hands to the policies:
// h = d alpha / d(mean x, mean y, conic a, b, c, opacity).
inline constexpr int kNumAlphaSlopes = 6;


void CheckGradientSize(std::span<const float> buffer, std::size_t expected, const char* name) {
  if (!buffer.empty() && buffer.size() != expected)
    throw std::invalid_argument(std::string("RenderOutputGradients: ") + name + " has " +
                                std::to_string(buffer.size()) + " values, expected " + std::to_string(expected) +
                                " (or none)");
}

// a * b + c, fused where the target has FMA. Only for the sums of the
// sweep: the replayed forward decisions (alpha, 1/255, 1e-4) keep the
// forward's unfused arithmetic. Either way the same on every thread count.
inline Float16 MulAdd(Float16 a, Float16 b, Float16 c) {
#if defined(__AVX512F__)
  return _mm512_fmadd_ps(a, b, c);
#else
  return a * b + c;
#endif
}

inline Float16 Load(const float* p) { return *reinterpret_cast<const Float16*>(p); }
inline void Store(float* p, Float16 v) { *reinterpret_cast<Float16*>(p) = v; }
inline Int16 LoadInt(const int32_t* p) { return *reinterpret_cast<const Int16*>(p); }
inline void StoreInt(int32_t* p, Int16 v) { *reinterpret_cast<Int16*>(p) = v; }

inline bool Any(Int16 mask) {
  uint64_t parts[8];
  std::memcpy(parts, &mask, sizeof mask);
  return (parts[0] | parts[1] | parts[2] | parts[3] | parts[4] | parts[5] | parts[6] | parts[7]) != 0;
}

// Pairwise sum of the 16 lanes, always in the same order.
inline float HorizontalSum(Float16 v) {
  using Float8 = float __attribute__((vector_size(32)));
  using Float4 = float __attribute__((vector_size(16)));
  const Float8 s8 = __builtin_shufflevector(v, v, 0, 1, 2, 3, 4, 5, 6, 7) +
                    __builtin_shufflevector(v, v, 8, 9, 10, 11, 12, 13, 14, 15);
  const Float4 s4 = __builtin_shufflevector(s8, s8, 0, 1, 2, 3) + __builtin_shufflevector(s8, s8, 4, 5, 6, 7);
  return (s4[0] + s4[2]) + (s4[1] + s4[3]);
}

const Int16 kLaneOffsets = {0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15};

// One tile's per-pixel state, lane = (y - y0) * 16 + (x - x0); each row of
// 16 lanes is one Float16. kNumInputs: what the policy reads per pixel.
template <int kNumInputs>
struct alignas(64) TileState {
  float transmittance[kTilePixels];
  float final_transmittance[kTilePixels];
  float behind[kNumBehindFeatures][kTilePixels];  // S_f: composite of the Gaussians behind (and the background)
  int32_t end[kTilePixels];                       // 1 + list position of the last Gaussian blended; 0: none
  float weight_sum[kTilePixels];                  // sum(w), as the forward sums it
  float depth_sum[kTilePixels];                   // sum(w z)
  float input[kNumInputs][kTilePixels];
};

struct TileJob {
  const DepthSortedGaussians* sorted;
  const TileLists* lists;
  const RenderOptions* options;
  int width, height;
};

struct TileBounds {
  int x0, y0, x1, y1;  // pixels [x0, x1) x [y0, y1)
  std::size_t tile;
};

TileBounds BoundsOf(const TileJob& job, int t) {
  const int tx = t % job.lists->tiles_x, ty = t / job.lists->tiles_x;
  const int x0 = tx * kTileSize, y0 = ty * kTileSize;
  return {x0, y0, std::min(x0 + kTileSize, job.width), std::min(y0 + kTileSize, job.height),
          static_cast<std::size_t>(t)};
}

// Replays the forward's blending of one tile (rasterizer.cc BlendRow: the
// same operations, so the same 1/255 and 1e-4 decisions) and records, per
// pixel, the final transmittance, the sums and where blending ended.
// colour, when not null, receives the composited colour (3 x kTilePixels,
// channel-major, without the background), as the forward sums it.
template <int kNumInputs>
void ReplayForward(const TileJob& job, const TileBounds& b, TileState<kNumInputs>& s, float* colour = nullptr) {
  alignas(64) float active[kTilePixels];
  std::fill(std::begin(s.transmittance), std::end(s.transmittance), 1.0f);
  std::fill(std::begin(s.weight_sum), std::end(s.weight_sum), 0.0f);
  std::fill(std::begin(s.depth_sum), std::end(s.depth_sum), 0.0f);
  std::fill(std::begin(s.end), std::end(s.end), 0);
  std::fill(std::begin(active), std::end(active), 0.0f);
  for (int y = b.y0; y < b.y1; ++y)
    std::fill(active + (y - b.y0) * kTileSize, active + (y - b.y0) * kTileSize + (b.x1 - b.x0), 1.0f);

  const std::size_t begin = job.lists->offsets[b.tile], end = job.lists->offsets[b.tile + 1];
  const Float16 zero{};
  for (std::size_t e = begin; e < end; ++e) {
    if ((e - begin) % 16 == 15) {
      Float16 any{};
      for (int lane0 = 0; lane0 < kTilePixels; lane0 += kTileSize) any += Load(active + lane0);
      if (!Any(any != 0.0f)) break;
    }
    const BlendGaussian& g = job.sorted->gaussians[job.lists->entries[e]];
    const int32_t position = static_cast<int32_t>(e - begin);
    const Int16 lane_x = kLaneOffsets + b.x0;
    const Float16 dx = g.mean_x - __builtin_convertvector(lane_x, Float16);
    for (int y = std::max(g.y_min, b.y0); y <= std::min(g.y_max, b.y1 - 1); ++y) {
      const int lane0 = (y - b.y0) * kTileSize;
      const float dy = g.mean_y - static_cast<float>(y);
      const Float16 alpha = GaussianAlpha(g.opacity, GaussianPower(g.conic_a, g.conic_b, g.conic_c, dx, dy));
      const Float16 act = Load(active + lane0);
      const Int16 live = (lane_x >= g.x_min) & (lane_x <= g.x_max) & (alpha >= kMinAlpha) & (act != 0.0f);
      const Float16 t = Load(s.transmittance + lane0);
      const Float16 next_t = t * (1.0f - alpha);
      const Int16 stop = live & (next_t < kMinTransmittance);
      const Int16 blend = live & ~stop;
      const Float16 w = blend ? alpha * t : zero;
      Store(s.weight_sum + lane0, Load(s.weight_sum + lane0) + w);
      Store(s.depth_sum + lane0, Load(s.depth_sum + lane0) + w * g.depth);
      if (colour)
        for (int c = 0; c < 3; ++c)
          Store(colour + c * kTilePixels + lane0, Load(colour + c * kTilePixels + lane0) + w * g.rgb[c]);
      Store(s.transmittance + lane0, blend ? next_t : t);
      Store(active + lane0, stop ? zero : act);
      StoreInt(s.end + lane0, blend ? Int16{} + (position + 1) : LoadInt(s.end + lane0));
    }
  }
}

// What one Gaussian contributes to the 16 pixels of a row, zero in the lanes
// where it was not blended.
struct RowContribution {
  Float16 slope[kNumAlphaSlopes];  // h = d alpha / d(mean x, mean y, conic a, b, c, opacity)
  Float16 d_alpha[kNumFeatures];   // d composite_f / d alpha = T (f - S_f); T_final / (1 - alpha) for f = 1
  Float16 weight;                  // w = alpha T = d composite_f / d f
};

// Undoes Gaussian g in one row (back to front) and returns its contribution:
// T before it is T after / (1 - alpha), and S_f <- alpha f + (1 - alpha) S_f.
// Inlined into the sweep so that the contribution stays in registers for the
// policy's sums instead of a round trip through memory (a profile's largest
// symbol when it was a call).
template <int kNumInputs>
[[gnu::always_inline]] inline bool UndoRow(const BlendGaussian& g, int32_t position, const TileBounds& b, int y, TileState<kNumInputs>& s,
             RowContribution& out) {
  const int lane0 = (y - b.y0) * kTileSize;
  const Int16 lane_x = kLaneOffsets + b.x0;
  const Int16 candidate = (lane_x >= g.x_min) & (lane_x <= g.x_max) & (LoadInt(s.end + lane0) > position);
  if (!Any(candidate)) return false;
  const Float16 dx = g.mean_x - __builtin_convertvector(lane_x, Float16);
  const float dy = g.mean_y - static_cast<float>(y);
  const Float16 power = GaussianPower(g.conic_a, g.conic_b, g.conic_c, dx, dy);
  // GaussianAlpha's operations, keeping exp(power) for the opacity slope.
  const Float16 zero{};
  const Float16 gauss = ExpNonPositive(power);
  const Float16 unclamped = g.opacity * gauss;
  const Float16 alpha = power > 0.0f ? zero : (unclamped > kMaxAlpha ? zero + kMaxAlpha : unclamped);
  const Int16 blended = candidate & (alpha >= kMinAlpha);
  if (!Any(blended)) return false;

  // Below the cap alpha = o exp(power); at the cap it is the constant 0.99.
  const Int16 sloped = blended & (unclamped <= kMaxAlpha);
  const Float16 one_minus = 1.0f - alpha;
  const Float16 inv_one_minus = 1.0f / one_minus;
  const Float16 t_after = Load(s.transmittance + lane0);
  const Float16 t = blended ? t_after * inv_one_minus : t_after;
  Store(s.transmittance + lane0, t);
  out.weight = blended ? alpha * t : zero;
  const float features[kNumBehindFeatures] = {g.rgb[0], g.rgb[1], g.rgb[2], g.depth};
  for (int f = 0; f < kNumBehindFeatures; ++f) {
    const Float16 behind = Load(s.behind[f] + lane0);
    out.d_alpha[f] = blended ? t * (features[f] - behind) : zero;
    Store(s.behind[f] + lane0, blended ? MulAdd(one_minus, behind, alpha * features[f]) : behind);
  }
  // sum(w) = 1 - T_final = 1 - prod (1 - alpha_j): no cancellation this way.
  out.d_alpha[kFeatureOne] = blended ? Load(s.final_transmittance + lane0) * inv_one_minus : zero;
  // power = -(a dx^2 + c dy^2) / 2 - b dx dy and d alpha / d power = alpha.
  const Float16 d_power_dx = 0.0f - (g.conic_a * dx + g.conic_b * dy);
  const Float16 d_power_dy = 0.0f - (g.conic_b * dx + g.conic_c * dy);
  const Float16 slopes[kNumAlphaSlopes] = {alpha * d_power_dx, alpha * d_power_dy, alpha * (-0.5f * dx * dx),
                                           alpha * (-dx * dy),  alpha * (-0.5f * dy * dy), gauss};
  for (int k = 0; k < kNumAlphaSlopes; ++k) out.slope[k] = sloped ? slopes[k] : zero;
  return true;
}

// What a replay of one tile's forward leaves for its backward sweep, kept
// between RenderForBackward and BackwardOfLastRender.
struct ReplayedTile {
  float transmittance[kTilePixels];
  float weight_sum[kTilePixels];
  float depth_sum[kTilePixels];
  int32_t end[kTilePixels];
};

// Sweeps one tile back to front; for every Gaussian blended into some pixel
// of it, writes the policy's per-row sums, reduced over the tile, to the
// Gaussian's slot for this tile. replayed: the tile's forward state when it
// was already replayed (RenderForBackward), else null (replayed here).
template <class Policy>
void SweepTile(const TileJob& job, const Policy& policy, int t, float* slot_sums, uint8_t* slot_touched,
               const ReplayedTile* replayed) {
  const TileBounds b = BoundsOf(job, t);
  TileState<Policy::kNumInputs> s;
  if (replayed) {
    std::copy(std::begin(replayed->transmittance), std::end(replayed->transmittance), std::begin(s.transmittance));
    std::copy(std::begin(replayed->weight_sum), std::end(replayed->weight_sum), std::begin(s.weight_sum));
    std::copy(std::begin(replayed->depth_sum), std::end(replayed->depth_sum), std::begin(s.depth_sum));
    std::copy(std::begin(replayed->end), std::end(replayed->end), std::begin(s.end));
  } else {
    ReplayForward(job, b, s);
  }
  const Float16 zero{};
  std::copy(std::begin(s.transmittance), std::end(s.transmittance), std::begin(s.final_transmittance));
  for (int f = 0; f < kNumBehindFeatures; ++f) {
    const float initial = f < 3 ? job.options->background[f] : 0.0f;
    std::fill(std::begin(s.behind[f]), std::end(s.behind[f]), initial);
  }
  policy.PreparePixels(b, s);

  int32_t max_end = 0;
  for (int32_t e : s.end) max_end = std::max(max_end, e);
  const std::size_t begin = job.lists->offsets[b.tile];
  RowContribution row;
  for (int32_t position = max_end - 1; position >= 0; --position) {
    const BlendGaussian& g = job.sorted->gaussians[job.lists->entries[begin + position]];
    Float16 sums[Policy::kNumSums];
    bool touched = false;
    for (int y = std::max(g.y_min, b.y0); y <= std::min(g.y_max, b.y1 - 1); ++y) {
      if (!UndoRow(g, position, b, y, s, row)) continue;
      if (!touched) std::fill(std::begin(sums), std::end(sums), zero);
      touched = true;
      policy.Accumulate(row, s, (y - b.y0) * kTileSize, g, sums);
    }
    if (!touched) continue;
    float* out = slot_sums + (begin + position) * Policy::kNumSums;
    for (int k = 0; k < Policy::kNumSums; ++k) out[k] = HorizontalSum(sums[k]);
    slot_touched[begin + position] = 1;
  }
}

// Per (tile, Gaussian) slot: the policy's sums over the tile's pixels, valid
// where touched (the Gaussian was blended into some pixel of the tile); the
// other slots are never read.
struct SlotSums {
  std::vector<float> sums;
  std::vector<uint8_t> touched;
};

template <class Policy>
void SweepAllTiles(const ViewLists& view, const RenderOptions& options, const Policy& policy, int width, int height,
                   SlotSums* slots, const std::vector<ReplayedTile>* replayed = nullptr) {
  const std::size_t num_slots = view.lists.entries.size();
  // Only grows: the touched slots are all written before they are read.
  if (slots->sums.size() < num_slots * Policy::kNumSums) slots->sums.resize(num_slots * Policy::kNumSums);
  slots->touched.assign(num_slots, 0);
  const TileJob job{&view.sorted, &view.lists, &options, width, height};
  tbb::parallel_for(0, view.lists.tiles_x * view.lists.tiles_y,
                    [&](int t) {
                      SweepTile(job, policy, t, slots->sums.data(), slots->touched.data(),
                                replayed ? &(*replayed)[t] : nullptr);
                    });
}

// Replays every tile's forward into *tiles and writes the rendered colour
// (3 W H, with the background) into *rgb.
void ReplayAllTiles(const ViewLists& view, const RenderOptions& options, int width, int height,
                    std::vector<ReplayedTile>* tiles, std::vector<float>* rgb) {
  const int num_tiles = view.lists.tiles_x * view.lists.tiles_y;
  tiles->resize(num_tiles);
  rgb->resize(3 * static_cast<std::size_t>(width) * height);
  const TileJob job{&view.sorted, &view.lists, &options, width, height};
  tbb::parallel_for(0, num_tiles, [&](int t) {
    const TileBounds b = BoundsOf(job, t);
    TileState<kNumFeatures> s;
    alignas(64) float colour[3 * kTilePixels] = {};
    ReplayForward(job, b, s, colour);
    ReplayedTile& out = (*tiles)[t];
    std::copy(std::begin(s.transmittance), std::end(s.transmittance), std::begin(out.transmittance));
    std::copy(std::begin(s.weight_sum), std::end(s.weight_sum), std::begin(out.weight_sum));
    std::copy(std::begin(s.depth_sum), std::end(s.depth_sum), std::begin(out.depth_sum));
    std::copy(std::begin(s.end), std::end(s.end), std::begin(out.end));
    for (int y = b.y0; y < b.y1; ++y)
      for (int x = b.x0; x < b.x1; ++x) {
        const int lane = (y - b.y0) * kTileSize + (x - b.x0);
        const std::size_t p = static_cast<std::size_t>(y) * width + x;
        for (int c = 0; c < 3; ++c)
          (*rgb)[3 * p + c] = colour[c * kTilePixels + lane] + s.transmittance[lane] * options.background[c];
      }
  });
}

// Sums sorted Gaussian s's touched slots in tile order; false when it was blended nowhere.
template <int kNumSums>
bool ReduceSlots(const TileLists& lists, std::size_t s, const SlotSums& slots, double* total) {
  std::fill(total, total + kNumSums, 0.0);
  bool any = false;
  for (std::size_t k = lists.slot_offsets[s]; k < lists.slot_offsets[s + 1]; ++k) {
    const std::size_t slot = lists.slots[k];
    if (!slots.touched[slot]) continue;
    any = true;
    for (int j = 0; j < kNumSums; ++j) total[j] += slots.sums[slot * kNumSums + j];
  }
  return any;
}

// ---- Gradient of a loss: first-order sums -----------------------------------

// Per pixel: the loss's gradient with respect to each composited feature:
// colour as given, depth sum D and weight sum W through depth = D / W, and
// alpha (whose derivative equals W's).
struct GradientPolicy {
  static constexpr int kNumInputs = kNumFeatures;
  static constexpr int kNumSums = kNumViewQuantities;
  const RenderOutputGradients* gradients;
  int width;

  template <class State>
  void PreparePixels(const TileBounds& b, State& s) const {
    for (auto& input : s.input) std::fill(std::begin(input), std::end(input), 0.0f);
    for (int y = b.y0; y < b.y1; ++y) {
      for (int x = b.x0; x < b.x1; ++x) {
        const int lane = (y - b.y0) * kTileSize + (x - b.x0);
        const std::size_t p = static_cast<std::size_t>(y) * width + x;
        for (int c = 0; c < 3; ++c) s.input[c][lane] = gradients->rgb.empty() ? 0.0f : gradients->rgb[3 * p + c];
        float d_one = gradients->alpha.empty() ? 0.0f : gradients->alpha[p];
        const float weight = s.weight_sum[lane];
        if (!gradients->depth.empty() && weight > 0.0f) {
          const float depth = s.depth_sum[lane] / weight;
          s.input[kFeatureDepth][lane] = gradients->depth[p] / weight;
          d_one -= gradients->depth[p] * depth / weight;
        }
        s.input[kFeatureOne][lane] = d_one;
      }
    }
  }

  template <class State>
  void Accumulate(const RowContribution& row, const State& s, int lane0, const BlendGaussian&, Float16* sums) const {
    Float16 d_alpha = row.d_alpha[0] * Load(s.input[0] + lane0);
    for (int f = 1; f < kNumFeatures; ++f) d_alpha = MulAdd(row.d_alpha[f], Load(s.input[f] + lane0), d_alpha);
    for (int k = 0; k < kNumAlphaSlopes; ++k) sums[k] = MulAdd(d_alpha, row.slope[k], sums[k]);
    for (int c = 0; c < 3; ++c) sums[kViewRed + c] = MulAdd(Load(s.input[c] + lane0), row.weight, sums[kViewRed + c]);
    sums[kViewDepth] = MulAdd(Load(s.input[kFeatureDepth] + lane0), row.weight, sums[kViewDepth]);
  }
};

// ---- Per-view information: second-order sums --------------------------------

// Per pixel and channel the gradient with respect to the Gaussian's view
// quantities is g = q h + w_f e_f (q: d out / d alpha, h: the alpha slopes,
// e_f: the channel's own feature), so sum g g^T needs only Q h h^T with
// Q = sum q^2, the cross terms q w_f h and w_f^2: colour channels never mix.
template <bool kRgb, bool kDepth>
struct InformationPolicy {
  static constexpr int kNumInputs = 2;  // 1 / sum(w) and the expected depth
  static constexpr int kNumSlopePairs = kNumAlphaSlopes * (kNumAlphaSlopes + 1) / 2;
  static constexpr int kRgbOffset = kNumSlopePairs;                                   // 3 x 6 cross, then w^2
  static constexpr int kDepthOffset = kRgbOffset + (kRgb ? 3 * kNumAlphaSlopes + 1 : 0);  // 6 cross, then w^2
  static constexpr int kNumSums = kDepthOffset + (kDepth ? kNumAlphaSlopes + 1 : 0);

  template <class State>
  void PreparePixels(const TileBounds&, State& s) const {
    for (int lane = 0; lane < kTilePixels; ++lane) {
      const float weight = s.weight_sum[lane];
      s.input[0][lane] = weight > 0.0f ? 1.0f / weight : 0.0f;
      s.input[1][lane] = weight > 0.0f ? s.depth_sum[lane] / weight : 0.0f;
    }
  }

  template <class State>
  void Accumulate(const RowContribution& row, const State& s, int lane0, const BlendGaussian&, Float16* sums) const {
    const Float16* h = row.slope;
    Float16 q2{};
    if constexpr (kRgb) {
      for (int c = 0; c < 3; ++c) {
        q2 += row.d_alpha[c] * row.d_alpha[c];
        const Float16 qw = row.d_alpha[c] * row.weight;
        for (int k = 0; k < kNumAlphaSlopes; ++k) sums[kRgbOffset + c * kNumAlphaSlopes + k] += qw * h[k];
      }
      sums[kRgbOffset + 3 * kNumAlphaSlopes] += row.weight * row.weight;
    }
    if constexpr (kDepth) {
      // depth = D / W: d depth / d alpha = (q_D - depth q_W) / W, d depth / d z = w / W.
      const Float16 inv_weight = Load(s.input[0] + lane0), depth = Load(s.input[1] + lane0);
      const Float16 qd = (row.d_alpha[kFeatureDepth] - depth * row.d_alpha[kFeatureOne]) * inv_weight;
      const Float16 wd = row.weight * inv_weight;
      q2 += qd * qd;
      const Float16 qw = qd * wd;
      for (int k = 0; k < kNumAlphaSlopes; ++k) sums[kDepthOffset + k] += qw * h[k];
      sums[kDepthOffset + kNumAlphaSlopes] += wd * wd;
    }
    int pair = 0;
    for (int i = 0; i < kNumAlphaSlopes; ++i) {
      const Float16 qh = q2 * h[i];
      for (int j = i; j < kNumAlphaSlopes; ++j) sums[pair++] += qh * h[j];
    }
  }

  // The Gaussian's packed 10 x 10 information from its reduced sums.
  static void Unpack(const double* total, double* packed) {
    std::fill(packed, packed + kNumPackedInformation, 0.0);
    int pair = 0;
    for (int i = 0; i < kNumAlphaSlopes; ++i)
      for (int j = i; j < kNumAlphaSlopes; ++j) packed[PackedInformationIndex(i, j)] = total[pair++];
    if constexpr (kRgb) {
      for (int c = 0; c < 3; ++c) {
        for (int k = 0; k < kNumAlphaSlopes; ++k)
          packed[PackedInformationIndex(k, kViewRed + c)] = total[kRgbOffset + c * kNumAlphaSlopes + k];
        packed[PackedInformationIndex(kViewRed + c, kViewRed + c)] = total[kRgbOffset + 3 * kNumAlphaSlopes];
      }
    }
    if constexpr (kDepth) {
      for (int k = 0; k < kNumAlphaSlopes; ++k)
        packed[PackedInformationIndex(k, kViewDepth)] = total[kDepthOffset + k];
      packed[PackedInformationIndex(kViewDepth, kViewDepth)] = total[kDepthOffset + kNumAlphaSlopes];
    }
  }
};

template <class Fn>
auto InArena(int num_threads, Fn&& fn) {
  if (num_threads == 0) return fn();
  tbb::task_arena arena(num_threads);
  return arena.execute(fn);
}

}  // namespace

// ---- BackwardRenderer ----------------------------------------------------------

struct BackwardRenderer::Workspace {
  ViewLists view;
  SlotSums slots;
  std::vector<Eigen::Matrix<double, kPoseDimension, 1>> pose_parts;
  // RenderForBackward's view, kept for BackwardOfLastRender.
  std::vector<ReplayedTile> replayed;
  const GaussianCloud* rendered_cloud = nullptr;
  RenderOptions rendered_options;
  int rendered_width = 0, rendered_height = 0;

  void Backward(const GaussianCloud& cloud, const PinholeCamera& camera, const Rigid3d& cam_from_world,
                const RenderOptions& options, const RenderOutputGradients& gradients, RenderBackwardResult* result);
  // The sweep and the per-Gaussian chain over the view already in `view`.
  void SweepAndChain(const GaussianCloud& cloud, const RenderOptions& options, int width, int height,
                     const RenderOutputGradients& gradients, const std::vector<ReplayedTile>* replayed,
                     RenderBackwardResult* result);
  template <bool kRgb, bool kDepth>
  void Information(const GaussianCloud& cloud, const PinholeCamera& camera, const Rigid3d& cam_from_world,
                   const RenderOptions& options, const InformationVisitor& visit);
};

void BackwardRenderer::Workspace::Backward(const GaussianCloud& cloud, const PinholeCamera& camera,
                                           const Rigid3d& cam_from_world, const RenderOptions& options,
                                           const RenderOutputGradients& gradients, RenderBackwardResult* result) {
  render_internal::BuildViewLists(cloud, camera, cam_from_world, options, /*with_slots=*/true, &view);
  SweepAndChain(cloud, options, camera.width, camera.height, gradients, nullptr, result);
}

void BackwardRenderer::Workspace::SweepAndChain(const GaussianCloud& cloud, const RenderOptions& options, int width,
                                                int height, const RenderOutputGradients& gradients,
                                                const std::vector<ReplayedTile>* replayed,
                                                RenderBackwardResult* result) {
  SweepAllTiles(view, options, GradientPolicy{&gradients, width}, width, height, &slots, replayed);

  const std::size_t n = cloud.size();
  const int k = cloud.num_sh_coefficients();
  GaussianGradients& out = result->gaussians;
  out.means.assign(3 * n, 0.0f);
  out.log_scales.assign(3 * n, 0.0f);
  out.rotations.assign(4 * n, 0.0f);
  out.opacity_logits.assign(n, 0.0f);
  out.sh.assign(3 * static_cast<std::size_t>(k) * n, 0.0f);
  result->means2d.assign(2 * n, 0.0f);
  result->rendered.assign(n, 0);

  const std::size_t num_sorted = view.sorted.gaussians.size();
  pose_parts.assign(num_sorted, Eigen::Matrix<double, kPoseDimension, 1>::Zero());
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, num_sorted, 256), [&](const auto& range) {
    ViewJacobian jac;
    for (std::size_t s = range.begin(); s != range.end(); ++s) {
      Eigen::Matrix<double, kNumViewQuantities, 1> d_view;
      const std::size_t i = view.sorted.source_index[s];
      result->rendered[i] = 1;
      if (!ReduceSlots<kNumViewQuantities>(view.lists, s, slots, d_view.data())) continue;
      result->means2d[2 * i] = static_cast<float>(d_view[kViewMeanX]);
      result->means2d[2 * i + 1] = static_cast<float>(d_view[kViewMeanY]);
      ComputeViewJacobian(cloud, i, view.camera, options, /*with_pose=*/true, &jac);
      const Eigen::Matrix<double, kNumBaseParameters, 1> d_base = jac.base.transpose().lazyProduct(d_view);
      for (int c = 0; c < 3; ++c) {
        out.means[3 * i + c] = static_cast<float>(d_base[kParamMeanX + c]);
        out.log_scales[3 * i + c] = static_cast<float>(d_base[kParamLogScale0 + c]);
      }
      for (int c = 0; c < 4; ++c) out.rotations[4 * i + c] = static_cast<float>(d_base[kParamRotW + c]);
      out.opacity_logits[i] = static_cast<float>(d_base[kParamOpacityLogit]);
      float* sh = &out.sh[i * k * 3];
      for (int c = 0; c < 3; ++c) {
        sh[c] = static_cast<float>(d_base[kParamDcRed + c]);
        for (int j = 1; j < jac.num_sh_coefficients; ++j)
          sh[j * 3 + c] = static_cast<float>(jac.sh_basis[j] * jac.colour_slope[c] * d_view[kViewRed + c]);
      }
      pose_parts[s] = jac.pose.transpose().lazyProduct(d_view);
    }
  });
  result->cam_from_world.setZero();
  for (const auto& part : pose_parts) result->cam_from_world += part;  // fixed order: deterministic
}

template <bool kRgb, bool kDepth>
void BackwardRenderer::Workspace::Information(const GaussianCloud& cloud, const PinholeCamera& camera,
                                              const Rigid3d& cam_from_world, const RenderOptions& options,
                                              const InformationVisitor& visit) {
  using Policy = InformationPolicy<kRgb, kDepth>;
  render_internal::BuildViewLists(cloud, camera, cam_from_world, options, /*with_slots=*/true, &view);
  SweepAllTiles(view, options, Policy{}, camera.width, camera.height, &slots);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, view.sorted.gaussians.size(), 512), [&](const auto& range) {
    double total[Policy::kNumSums], packed[kNumPackedInformation];
    for (std::size_t s = range.begin(); s != range.end(); ++s) {
      if (!ReduceSlots<Policy::kNumSums>(view.lists, s, slots, total)) continue;
      Policy::Unpack(total, packed);
      visit(view.sorted.source_index[s], packed);
    }
  });
}

BackwardRenderer::BackwardRenderer() : workspace_(std::make_unique<Workspace>()) {}
BackwardRenderer::~BackwardRenderer() = default;
BackwardRenderer::BackwardRenderer(BackwardRenderer&&) noexcept = default;
BackwardRenderer& BackwardRenderer::operator=(BackwardRenderer&&) noexcept = default;

void BackwardRenderer::Backward(const GaussianCloud& cloud, const PinholeCamera& camera, const Rigid3d& cam_from_world,
                                const RenderOptions& options, const RenderOutputGradients& output_gradients,
                                RenderBackwardResult* result) {
  render_internal::CheckRenderInputs(cloud, camera, options);
  const std::size_t pixels = static_cast<std::size_t>(camera.width) * camera.height;
  CheckGradientSize(output_gradients.rgb, 3 * pixels, "rgb");
  CheckGradientSize(output_gradients.alpha, pixels, "alpha");
  CheckGradientSize(output_gradients.depth, pixels, "depth");
  InArena(options.num_threads,
          [&] { workspace_->Backward(cloud, camera, cam_from_world, options, output_gradients, result); });
}

void BackwardRenderer::RenderForBackward(const GaussianCloud& cloud, const PinholeCamera& camera,
                                         const Rigid3d& cam_from_world, const RenderOptions& options,
                                         std::vector<float>* rgb) {
  render_internal::CheckRenderInputs(cloud, camera, options);
  Workspace& w = *workspace_;
  w.rendered_cloud = nullptr;
  InArena(options.num_threads, [&] {
    render_internal::BuildViewLists(cloud, camera, cam_from_world, options, /*with_slots=*/true, &w.view);
    ReplayAllTiles(w.view, options, camera.width, camera.height, &w.replayed, rgb);
  });
  w.rendered_cloud = &cloud;
  w.rendered_options = options;
  w.rendered_width = camera.width;
  w.rendered_height = camera.height;
}

void BackwardRenderer::BackwardOfLastRender(const RenderOutputGradients& output_gradients,
                                            RenderBackwardResult* result) {
  Workspace& w = *workspace_;
  if (!w.rendered_cloud)
    throw std::invalid_argument("BackwardOfLastRender: no RenderForBackward since the last backward pass");
  const std::size_t pixels = static_cast<std::size_t>(w.rendered_width) * w.rendered_height;
  CheckGradientSize(output_gradients.rgb, 3 * pixels, "rgb");
  CheckGradientSize(output_gradients.alpha, pixels, "alpha");
  CheckGradientSize(output_gradients.depth, pixels, "depth");
  InArena(w.rendered_options.num_threads, [&] {
    w.SweepAndChain(*w.rendered_cloud, w.rendered_options, w.rendered_width, w.rendered_height, output_gradients,
                    &w.replayed, result);
  });
  w.rendered_cloud = nullptr;
}

void BackwardRenderer::VisitInformation(const GaussianCloud& cloud, const PinholeCamera& camera,
                                        const Rigid3d& cam_from_world, const RenderOptions& options,
                                        const InformationChannels& channels, const InformationVisitor& visit) {
  render_internal::CheckRenderInputs(cloud, camera, options);
  InArena(options.num_threads, [&] {
    Workspace& w = *workspace_;
    if (channels.rgb && channels.depth) w.Information<true, true>(cloud, camera, cam_from_world, options, visit);
    else if (channels.depth) w.Information<false, true>(cloud, camera, cam_from_world, options, visit);
    else if (channels.rgb) w.Information<true, false>(cloud, camera, cam_from_world, options, visit);
  });
}

RenderBackwardResult RenderBackward(const GaussianCloud& cloud, const PinholeCamera& camera,
                                    const Rigid3d& cam_from_world, const RenderOptions& options,
                                    const RenderOutputGradients& output_gradients) {
  RenderBackwardResult result;
  BackwardRenderer().Backward(cloud, camera, cam_from_world, options, output_gradients, &result);
  return result;
}

void VisitViewInformation(const GaussianCloud& cloud, const PinholeCamera& camera, const Rigid3d& cam_from_world,
                          const RenderOptions& options, const InformationChannels& channels,
                          const InformationVisitor& visit) {
  BackwardRenderer().VisitInformation(cloud, camera, cam_from_world, options, channels, visit);
}

}  // namespace ugs
