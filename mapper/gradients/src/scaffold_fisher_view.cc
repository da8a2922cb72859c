#include "scaffold_fisher_view.h"

#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <algorithm>

namespace ugs::gradients_internal {
namespace {

using render_internal::ScaffoldViewActivations;
using render_internal::ViewLists;

// Tiles per reduction batch. The batch is fixed (not the thread count) and
// its tiles are reduced in tile order, so the sums are identical for any
// number of threads; it bounds the memory of the per-tile anchor sums.
constexpr int kTileBatch = 64;

// One tile's feature information: per anchor it touched (visible index,
// in order of first appearance in the tile's list), F sums.
struct TileFeatures {
  std::vector<uint32_t> anchors;
  std::vector<double> sums;
};

// The per-Gaussian rows every pixel of the view reads, by sorted index.
struct ViewRows {
  std::vector<float> feature;   // kNumFeatureQuantities x F each
  std::vector<double> offset;   // kNumOffsetRows each
  std::vector<uint32_t> anchor;  // visible anchor index
};

struct TileScratch {
  PixelBlendReplay replay;
  std::vector<int32_t> local_of_anchor;    // per visible anchor: its index in the tile's anchors, or -1
  std::vector<int32_t> local_of_position;  // per tile-list position: its anchor's local index
  std::vector<int32_t> pool_of_local;      // per tile anchor: its accumulator in `pool`, or -1
  std::vector<int32_t> pixel_locals;       // the tile anchors the current pixel touched, in order
  std::vector<float> pool;                 // channels x F per touched anchor
};

// ---- The per-pair arithmetic (the pass's bulk), specialised on the
// channels and, for the default F = 32, on the feature width.

// acc[ch] (F each) = (first) or += d out_ch / d f through one Gaussian:
// d_alpha_ch * sum_k h_k C[k] over the rows its alpha reaches (conic,
// opacity; h = 0 where alpha is capped) plus, for a colour channel,
// weight * its own colour row.
template <bool kRgb, bool kDepth, int kF, bool kFirst>
void AddDerivatives(const BlendedContribution& c, const ChannelGradient* g, const float* __restrict rows,
                    int runtime_f, float* __restrict acc) {
  constexpr int kChannels = (kRgb ? 3 : 0) + (kDepth ? 1 : 0);
  const int f = kF > 0 ? kF : runtime_f;
  const float h0 = c.slope[2], h1 = c.slope[3], h2 = c.slope[4], h3 = c.slope[5];
  float d[kChannels], w[kChannels];
  for (int ch = 0; ch < kChannels; ++ch) d[ch] = g[ch].d_alpha, w[ch] = g[ch].weight;
  const float* __restrict own = rows + kFeatureRed * f;
  for (int i = 0; i < f; ++i) {
    const float reach = h0 * rows[i] + h1 * rows[f + i] + h2 * rows[2 * f + i] + h3 * rows[3 * f + i];
    if constexpr (kRgb)
      for (int ch = 0; ch < 3; ++ch) {
        const float v = d[ch] * reach + w[ch] * own[ch * f + i];
        acc[ch * f + i] = kFirst ? v : acc[ch * f + i] + v;
      }
    if constexpr (kDepth) {
      const float v = d[kChannels - 1] * reach;  // the depth z does not depend on f
      acc[(kChannels - 1) * f + i] = kFirst ? v : acc[(kChannels - 1) * f + i] + v;
    }
  }
}

// sums (F) += sum over the channels of acc[ch]^2.
template <int kChannels, int kF>
void AddSquares(const float* __restrict acc, int runtime_f, double* __restrict sums) {
  const int f = kF > 0 ? kF : runtime_f;
  for (int i = 0; i < f; ++i) {
    double square = 0;
    for (int ch = 0; ch < kChannels; ++ch) square += double(acc[ch * f + i]) * acc[ch * f + i];
    sums[i] += square;
  }
}

struct PairKernels {
  void (*first)(const BlendedContribution&, const ChannelGradient*, const float*, int, float*);
  void (*add)(const BlendedContribution&, const ChannelGradient*, const float*, int, float*);
  void (*squares)(const float*, int, double*);
};

template <bool kRgb, bool kDepth, int kF>
PairKernels KernelsFor() {
  return {&AddDerivatives<kRgb, kDepth, kF, true>, &AddDerivatives<kRgb, kDepth, kF, false>,
          &AddSquares<(kRgb ? 3 : 0) + (kDepth ? 1 : 0), kF>};
}

template <int kF>
PairKernels KernelsFor(const OutputChannels& channels) {
  if (channels.rgb && channels.depth) return KernelsFor<true, true, kF>();
  if (channels.rgb) return KernelsFor<true, false, kF>();
  return KernelsFor<false, true, kF>();
}

PairKernels KernelsFor(const OutputChannels& channels, int f) {
  return f == 32 ? KernelsFor<32>(channels) : KernelsFor<0>(channels);
}

// What a tile's pass reads.
struct Pass {
  const ViewLists* lists;
  const ViewRows* rows;
  const ScaffoldInformationOptions* options;
  int width, height, feat_dim, num_visible;
  double* offset_slots;  // per tile-list entry: 3 sums
  PairKernels kernels;
};

// Maps the tile's list positions to its distinct anchors; sizes the sums.
void IndexTileAnchors(const Pass& pass, int t, TileScratch& s, TileFeatures& out) {
  const auto& lists = pass.lists->lists;
  const std::size_t begin = lists.offsets[t], end = lists.offsets[t + 1];
  if (s.local_of_anchor.size() != static_cast<std::size_t>(pass.num_visible))
    s.local_of_anchor.assign(pass.num_visible, -1);
  out.anchors.clear();
  s.local_of_position.resize(end - begin);
  for (std::size_t e = begin; e < end; ++e) {
    const uint32_t v = pass.rows->anchor[lists.entries[e]];
    if (s.local_of_anchor[v] < 0) {
      s.local_of_anchor[v] = static_cast<int32_t>(out.anchors.size());
      out.anchors.push_back(v);
    }
    s.local_of_position[e - begin] = s.local_of_anchor[v];
  }
  out.sums.assign(out.anchors.size() * pass.feat_dim, 0.0);
  s.pool_of_local.assign(out.anchors.size(), -1);
}

// One pixel's squared offset derivatives of one Gaussian, into its slot.
void AddOffsetInformation(const BlendedContribution& c, const ChannelGradient* g, int num_channels,
                          const double* rows, double* slot) {
  double reach[3] = {0, 0, 0};
  for (int k = 0; k < kNumAlphaSlopes; ++k)
    for (int m = 0; m < 3; ++m) reach[m] += double(c.slope[k]) * rows[k * 3 + m];
  for (int ch = 0; ch < num_channels; ++ch)
    for (int m = 0; m < 3; ++m) {
      const double d = double(g[ch].d_alpha) * reach[m] + double(g[ch].weight) * rows[g[ch].quantity * 3 + m];
      slot[m] += d * d;
    }
}

// The current pixel's accumulator of tile anchor `local` (channels x F);
// *first when it was just taken (its values are then to be written).
float* PixelAccumulator(int local, int size, TileScratch& s, bool* first) {
  int32_t& slot = s.pool_of_local[local];
  *first = slot < 0;
  if (*first) {
    slot = static_cast<int32_t>(s.pixel_locals.size());
    s.pixel_locals.push_back(local);
    if (s.pool.size() < s.pixel_locals.size() * size) s.pool.resize(2 * s.pixel_locals.size() * size);
  }
  return s.pool.data() + std::size_t(slot) * size;
}

// Squares each touched anchor's per-pixel derivative into the tile's sums.
void FlushPixel(const Pass& pass, TileScratch& s, TileFeatures& out) {
  const int f = pass.feat_dim, size = f * pass.options->channels.count();
  for (std::size_t n = 0; n < s.pixel_locals.size(); ++n) {
    const int local = s.pixel_locals[n];
    pass.kernels.squares(s.pool.data() + n * size, f, &out.sums[std::size_t(local) * f]);
    s.pool_of_local[local] = -1;
  }
  s.pixel_locals.clear();
}

void AccumulatePixel(const Pass& pass, std::size_t begin, const PixelBlend& p, TileScratch& s, TileFeatures& out) {
  const int f = pass.feat_dim, num_channels = pass.options->channels.count();
  const bool drop = pass.options->drop_feature_cross_terms;
  ChannelGradient g[4];
  for (const BlendedContribution& c : p.contributions) {
    ChannelGradients(p, c, pass.options->channels, g);
    AddOffsetInformation(c, g, num_channels, &pass.rows->offset[std::size_t(c.sorted) * kNumOffsetRows],
                         pass.offset_slots + (begin + c.position) * 3);
    const float* rows = &pass.rows->feature[std::size_t(c.sorted) * kNumFeatureQuantities * f];
    bool first;
    float* acc = PixelAccumulator(s.local_of_position[c.position], f * num_channels, s, &first);
    (first ? pass.kernels.first : pass.kernels.add)(c, g, rows, f, acc);
    if (drop) FlushPixel(pass, s, out);  // squared per Gaussian: no cross terms
  }
  FlushPixel(pass, s, out);
}

void ProcessTile(const Pass& pass, int t, TileScratch& s, TileFeatures& out) {
  IndexTileAnchors(pass, t, s, out);
  const std::size_t begin = pass.lists->lists.offsets[t];
  s.replay.ForEachPixel(*pass.lists, pass.width, pass.height, t, pass.options->render.background,
                        [&](const PixelBlend& p) { AccumulatePixel(pass, begin, p, s, out); });
  for (uint32_t v : out.anchors) s.local_of_anchor[v] = -1;  // clean for the next tile
}

}  // namespace

struct ScaffoldViewInformation::Workspace {
  ViewLists lists;
  ViewRows rows;
  std::vector<double> offset_slots;
  std::vector<TileFeatures> batch = std::vector<TileFeatures>(kTileBatch);
  tbb::enumerable_thread_specific<TileScratch> scratch;
  tbb::enumerable_thread_specific<FeatureJacobianScratch> jacobian_scratch;

  void ComputeRows(const DecodedScaffoldView& view, const ScaffoldJacobianWeights& weights,
                   const RenderOptions& render);
  void ReduceOffsets(const DecodedScaffoldView& view, double* offsets) const;
  void ReduceBatch(const ScaffoldViewActivations& act, int count, int f, double* features) const;
};

void ScaffoldViewInformation::Workspace::ComputeRows(const DecodedScaffoldView& view,
                                                     const ScaffoldJacobianWeights& weights,
                                                     const RenderOptions& render) {
  const std::size_t n = lists.sorted.gaussians.size(), f = weights.feat_dim, k = weights.n_offsets;
  rows.feature.resize(n * kNumFeatureQuantities * f);
  rows.offset.resize(n * kNumOffsetRows);
  rows.anchor.resize(n);
  const ScaffoldViewActivations& act = *view.activations;
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 64), [&](const auto& range) {
    ViewJacobian jac;
    FeatureJacobianScratch& scratch = jacobian_scratch.local();
    for (std::size_t s = range.begin(); s != range.end(); ++s) {
      const std::size_t i = lists.sorted.source_index[s];
      ComputeViewJacobian(*view.cloud, i, lists.camera, render, /*with_pose=*/false, &jac);
      const std::size_t v = act.kept_slots[i] / k;
      rows.anchor[s] = static_cast<uint32_t>(v);
      OffsetJacobian(*view.model, act.visible[v], jac, &rows.offset[s * kNumOffsetRows]);
      FeatureJacobian(weights, act, i, jac, &scratch, &rows.feature[s * kNumFeatureQuantities * f]);
    }
  });
}

// Each sorted Gaussian's slots summed in tile order into its element.
void ScaffoldViewInformation::Workspace::ReduceOffsets(const DecodedScaffoldView& view, double* offsets) const {
  const auto& tiles = lists.lists;
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, lists.sorted.gaussians.size(), 512), [&](const auto& range) {
    for (std::size_t s = range.begin(); s != range.end(); ++s) {
      double sum[3] = {0, 0, 0};
      for (std::size_t k = tiles.slot_offsets[s]; k < tiles.slot_offsets[s + 1]; ++k)
        for (int m = 0; m < 3; ++m) sum[m] += offset_slots[tiles.slots[k] * 3 + m];
      double* out = offsets + std::size_t((*view.elements)[lists.sorted.source_index[s]]) * 3;
      for (int m = 0; m < 3; ++m) out[m] += sum[m];
    }
  });
}

void ScaffoldViewInformation::Workspace::ReduceBatch(const ScaffoldViewActivations& act, int count, int f,
                                                     double* features) const {
  for (int b = 0; b < count; ++b) {
    const TileFeatures& tile = batch[b];
    for (std::size_t l = 0; l < tile.anchors.size(); ++l) {
      double* out = features + std::size_t(act.visible[tile.anchors[l]]) * f;
      for (int i = 0; i < f; ++i) out[i] += tile.sums[l * f + i];
    }
  }
}

ScaffoldViewInformation::ScaffoldViewInformation() : workspace_(std::make_unique<Workspace>()) {}
ScaffoldViewInformation::~ScaffoldViewInformation() = default;

void ScaffoldViewInformation::Add(const DecodedScaffoldView& view, const ScaffoldJacobianWeights& weights,
                                  const ScaffoldInformationOptions& options, double* offsets, double* features) {
  Workspace& w = *workspace_;
  render_internal::BuildViewLists(*view.cloud, *view.camera, *view.cam_from_world, options.render,
                                  /*with_slots=*/true, &w.lists);
  w.ComputeRows(view, weights, options.render);
  w.offset_slots.assign(w.lists.lists.entries.size() * 3, 0.0);
  const Pass pass{&w.lists,
                  &w.rows,
                  &options,
                  view.camera->width,
                  view.camera->height,
                  weights.feat_dim,
                  static_cast<int>(view.activations->num_visible()),
                  w.offset_slots.data(),
                  KernelsFor(options.channels, weights.feat_dim)};
  const int num_tiles = w.lists.lists.tiles_x * w.lists.lists.tiles_y;
  for (int first = 0; first < num_tiles; first += kTileBatch) {
    const int count = std::min(kTileBatch, num_tiles - first);
    tbb::parallel_for(0, count, [&](int b) { ProcessTile(pass, first + b, w.scratch.local(), w.batch[b]); });
    w.ReduceBatch(*view.activations, count, weights.feat_dim, features);
  }
  w.ReduceOffsets(view, offsets);
}

}  // namespace ugs::gradients_internal
