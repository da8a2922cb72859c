// Internal to the trainer: Scaffold-GS's anchor statistics, growing and
// pruning (scaffold-gs.md section 4, training_statis / adjust_anchor /
// anchor_growing), on the model's per-anchor arrays.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "ugs/formats/scaffold_gs.h"
#include "ugs/mapper/counter_random.h"
#include "ugs/render/internal/scaffold_decode.h"

namespace ugs::training_internal {

struct AnchorStatistics {
  std::vector<float> opacity_accum;         // N: sum of clamp_min(tanh, 0) over the k slots, per visible view
  std::vector<int32_t> anchor_demon;        // N: views in which the anchor was visible
  std::vector<float> offset_gradient_accum;  // Nk: sum of |dL / d mean2D| (NDC units)
  std::vector<int32_t> offset_denom;        // Nk

  void Reset(std::size_t num_anchors, int k);
};

// One iteration's statistics (training_statis). means2d: the rasterizer's
// dL / d (u, v) in pixels and its rendered flags, per decoded Gaussian
// (kept slot order); the NDC scaling (W / 2, H / 2) is applied here.
void AddStatistics(const render_internal::ScaffoldViewActivations& act, const std::vector<float>& means2d,
                   const std::vector<uint8_t>& rendered, int width, int height, AnchorStatistics* stats);

struct AdjustParameters {
  int check_interval = 100;
  double success_threshold = 0.8;
  double grad_threshold = 0.0002;
  double min_opacity = 0.005;
  int update_depth = 3, update_init_factor = 16, update_hierarchy_factor = 4;
  double max_log_scale = 0.05;
};

struct AdjustCounts {
  std::size_t grown = 0, pruned = 0;
  std::size_t levels_skipped_zero_size = 0;
};

// Grows anchors (appended to every per-anchor array of the model and to the
// statistics, zeroed) and resets the ready offsets' statistics. Returns the
// number added. random: this adjust's own stream.
std::size_t GrowAnchors(const AdjustParameters& params, const CounterRandom& random, ScaffoldGsModel* model,
                        AnchorStatistics* stats, std::size_t* levels_skipped);

// The anchors to keep (1) after pruning; resets the opacity statistics of
// every anchor seen often enough to be judged.
std::vector<uint8_t> PruneMask(const AdjustParameters& params, AnchorStatistics* stats, std::size_t* pruned);

// Keeps the flagged anchors in the model and the statistics.
void KeepAnchors(const std::vector<uint8_t>& keep, ScaffoldGsModel* model, AnchorStatistics* stats);

// scaling[:, 3:6] = min(scaling, max_log_scale).
void ClampScalings(double max_log_scale, ScaffoldGsModel* model);

}  // namespace ugs::training_internal
