#include "anchor_adjust.h"

#include "training_common.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <unordered_map>
#include <unordered_set>

namespace ugs::training_internal {
namespace {

using Cell = std::array<int64_t, 3>;
struct CellHash {
  std::size_t operator()(const Cell& c) const {
    std::uint64_t h = MixBits(static_cast<std::uint64_t>(c[0]));
    h = MixBits(h ^ static_cast<std::uint64_t>(c[1]));
    return MixBits(h ^ static_cast<std::uint64_t>(c[2]));
  }
};

Cell CellOf(const float p[3], double size) {
  // torch.round: half to even, as std::nearbyint in the default rounding mode.
  return {static_cast<int64_t>(std::nearbyint(p[0] / size)), static_cast<int64_t>(std::nearbyint(p[1] / size)),
          static_cast<int64_t>(std::nearbyint(p[2] / size))};
}

}  // namespace

void AnchorStatistics::Reset(std::size_t n, int k) {
  opacity_accum.assign(n, 0.0f);
  anchor_demon.assign(n, 0);
  offset_gradient_accum.assign(n * k, 0.0f);
  offset_denom.assign(n * k, 0);
}

void AddStatistics(const render_internal::ScaffoldViewActivations& act, const std::vector<float>& means2d,
                   const std::vector<uint8_t>& rendered, int width, int height, AnchorStatistics* stats) {
  const std::size_t k = act.n_offsets;
  for (std::size_t v = 0; v < act.num_visible(); ++v) {
    const std::size_t a = act.visible[v];
    float sum = 0;
    for (std::size_t j = 0; j < k; ++j) sum += std::max(0.0f, std::tanh(act.opacity_pre[v * k + j]));
    stats->opacity_accum[a] += sum;
    stats->anchor_demon[a] += 1;
  }
  const float sx = 0.5f * width, sy = 0.5f * height;
  for (std::size_t i = 0; i < act.kept_slots.size(); ++i) {
    if (!rendered[i]) continue;
    const std::size_t slot = act.kept_slots[i];
    const std::size_t global = std::size_t(act.visible[slot / k]) * k + slot % k;
    const float gx = means2d[2 * i] * sx, gy = means2d[2 * i + 1] * sy;
    stats->offset_gradient_accum[global] += std::sqrt(gx * gx + gy * gy);
    stats->offset_denom[global] += 1;
  }
}

std::size_t GrowAnchors(const AdjustParameters& params, const CounterRandom& random, ScaffoldGsModel* model,
                        AnchorStatistics* stats, std::size_t* levels_skipped) {
  const std::size_t k = model->config.n_offsets, f = model->config.feat_dim;
  const std::size_t initial = model->anchors.size() / 3, init_slots = initial * k;
  const double ready_count = params.check_interval * params.success_threshold * 0.5;
  std::vector<float> gradient(init_slots, 0.0f);
  std::vector<uint8_t> ready(init_slots, 0);
  for (std::size_t s = 0; s < init_slots; ++s) {
    ready[s] = stats->offset_denom[s] > ready_count;
    gradient[s] = stats->offset_denom[s] > 0 ? stats->offset_gradient_accum[s] / stats->offset_denom[s] : 0.0f;
  }
  std::size_t added = 0;
  for (int level = 0; level < params.update_depth; ++level) {
    if (level > 0 && added == 0) continue;  // the reference's `length_inc == 0 -> continue`
    const double threshold = params.grad_threshold * std::pow(double(params.update_hierarchy_factor / 2), level);
    const int divisor = static_cast<int>(std::pow(params.update_hierarchy_factor, level));
    const double size = model->config.voxel_size * double(params.update_init_factor / divisor);
    if (!(size > 0)) {  // divergence: the reference divides by 0 here (scaffold-gs.md section 4)
      ++*levels_skipped;
      continue;
    }
    const double keep_probability = 1.0 - std::pow(0.5, level + 1);  // U > 0.5^(i+1)
    const CounterRandom draws = random.Key({level});
    // Existing anchors' cells (all current anchors, those added at lower levels too).
    const std::size_t current = model->anchors.size() / 3;
    std::unordered_set<Cell, CellHash> existing;
    existing.reserve(current);
    for (std::size_t a = 0; a < current; ++a) existing.insert(CellOf(&model->anchors[3 * a], size));
    // Candidate cells, in first-seen slot order; features merged by max.
    std::unordered_map<Cell, std::size_t, CellHash> index;
    std::vector<Cell> cells;
    std::vector<float> features;
    for (std::size_t s = 0; s < init_slots; ++s) {
      if (!ready[s] || gradient[s] < threshold) continue;
      if (!(draws.Uniform(s) > 1.0 - keep_probability)) continue;
      const std::size_t a = s / k;
      float p[3];
      for (int c = 0; c < 3; ++c)
        p[c] = model->anchors[3 * a + c] + model->offsets[3 * s + c] * std::exp(model->scalings[6 * a + c]);
      const Cell cell = CellOf(p, size);
      if (existing.count(cell)) continue;
      auto [it, fresh] = index.try_emplace(cell, cells.size());
      const float* feature = &model->features[a * f];
      if (fresh) {
        cells.push_back(cell);
        features.insert(features.end(), feature, feature + f);
      } else {
        float* merged = &features[it->second * f];
        for (std::size_t e = 0; e < f; ++e) merged[e] = std::max(merged[e], feature[e]);
      }
    }
    // Storage order: sorted cells, so the result does not depend on hashing.
    std::vector<std::size_t> order(cells.size());
    for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
    std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return cells[a] < cells[b]; });
    const float log_size = static_cast<float>(std::log(size));
    for (std::size_t i : order) {
      for (int c = 0; c < 3; ++c) model->anchors.push_back(static_cast<float>(cells[i][c] * size));
      model->features.insert(model->features.end(), features.begin() + i * f, features.begin() + (i + 1) * f);
      model->offsets.insert(model->offsets.end(), 3 * k, 0.0f);
      model->scalings.insert(model->scalings.end(), 6, log_size);
      model->rotations.insert(model->rotations.end(), {1.0f, 0.0f, 0.0f, 0.0f});
      model->opacity_logits.push_back(-2.1972246f);
    }
    added += cells.size();
  }
  for (std::size_t s = 0; s < init_slots; ++s)
    if (ready[s]) stats->offset_denom[s] = 0, stats->offset_gradient_accum[s] = 0;
  const std::size_t n = model->anchors.size() / 3;
  stats->opacity_accum.resize(n, 0.0f);
  stats->anchor_demon.resize(n, 0);
  stats->offset_gradient_accum.resize(n * k, 0.0f);
  stats->offset_denom.resize(n * k, 0);
  return added;
}

std::vector<uint8_t> PruneMask(const AdjustParameters& params, AnchorStatistics* stats, std::size_t* pruned) {
  const std::size_t n = stats->anchor_demon.size();
  const double judged = params.check_interval * params.success_threshold;
  std::vector<uint8_t> keep(n, 1);
  *pruned = 0;
  for (std::size_t a = 0; a < n; ++a) {
    if (!(stats->anchor_demon[a] > judged)) continue;
    if (stats->opacity_accum[a] < params.min_opacity * stats->anchor_demon[a]) keep[a] = 0, ++*pruned;
    stats->opacity_accum[a] = 0;
    stats->anchor_demon[a] = 0;
  }
  return keep;
}

void KeepAnchors(const std::vector<uint8_t>& keep, ScaffoldGsModel* model, AnchorStatistics* stats) {
  const std::size_t k = model->config.n_offsets, f = model->config.feat_dim;
  KeepRows(keep, 3, &model->anchors);
  KeepRows(keep, 3 * k, &model->offsets);
  KeepRows(keep, f, &model->features);
  KeepRows(keep, 6, &model->scalings);
  KeepRows(keep, 4, &model->rotations);
  KeepRows(keep, 1, &model->opacity_logits);
  KeepRows(keep, 1, &stats->opacity_accum);
  KeepRows(keep, 1, &stats->anchor_demon);
  KeepRows(keep, k, &stats->offset_gradient_accum);
  KeepRows(keep, k, &stats->offset_denom);
}

void ClampScalings(double max_log_scale, ScaffoldGsModel* model) {
  const float limit = static_cast<float>(max_log_scale);
  const std::size_t n = model->scalings.size() / 6;
  for (std::size_t a = 0; a < n; ++a)
    for (int c = 3; c < 6; ++c) model->scalings[6 * a + c] = std::min(model->scalings[6 * a + c], limit);
}

}  // namespace ugs::training_internal
