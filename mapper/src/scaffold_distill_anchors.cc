// The distiller's anchors: voxelised target means, split voxels, offsets
// that reproduce the means, and the initial model (scaffold_distill.h).
// Compiled with -ffp-contract=off: DecodedMean must round as the decoder.
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numeric>

#include "scaffold_distill_internal.h"
#include "ugs/mapper/counter_random.h"
#include "ugs/mapper/scaffold_model_init.h"

namespace ugs::distill_internal {
namespace {

using VoxelKey = std::array<int64_t, 3>;

VoxelKey KeyOf(const float* p, double voxel_size) {
  return {static_cast<int64_t>(std::floor(p[0] / voxel_size)), static_cast<int64_t>(std::floor(p[1] / voxel_size)),
          static_cast<int64_t>(std::floor(p[2] / voxel_size))};
}

// Target indices grouped by voxel: sorted by (voxel, index).
std::vector<std::pair<VoxelKey, uint32_t>> SortedByVoxel(const GaussianCloud& target, double voxel_size) {
  std::vector<std::pair<VoxelKey, uint32_t>> keyed(target.size());
  for (std::size_t i = 0; i < target.size(); ++i)
    keyed[i] = {KeyOf(&target.means[3 * i], voxel_size), static_cast<uint32_t>(i)};
  std::sort(keyed.begin(), keyed.end());
  return keyed;
}

std::size_t OccupiedVoxels(const GaussianCloud& target, double voxel_size) {
  const auto keyed = SortedByVoxel(target, voxel_size);
  std::size_t count = 0;
  for (std::size_t i = 0; i < keyed.size(); ++i) count += i == 0 || keyed[i].first != keyed[i - 1].first;
  return count;
}

// Splits members[begin, end) into parts of at most k, halving along the
// longest extent of their means (ties by index: deterministic).
void Split(const GaussianCloud& target, std::vector<uint32_t>& members, std::size_t begin, std::size_t end, int k,
           std::vector<std::pair<std::size_t, std::size_t>>* parts) {
  const std::size_t n = end - begin;
  if (n <= static_cast<std::size_t>(k)) {
    parts->push_back({begin, end});
    return;
  }
  float lo[3], hi[3];
  std::fill(lo, lo + 3, std::numeric_limits<float>::infinity());
  std::fill(hi, hi + 3, -std::numeric_limits<float>::infinity());
  for (std::size_t i = begin; i < end; ++i)
    for (int c = 0; c < 3; ++c) {
      lo[c] = std::min(lo[c], target.means[3 * members[i] + c]);
      hi[c] = std::max(hi[c], target.means[3 * members[i] + c]);
    }
  int axis = 0;
  for (int c = 1; c < 3; ++c)
    if (hi[c] - lo[c] > hi[axis] - lo[axis]) axis = c;
  // Parts of at most k on both sides: left gets floor(n * left_parts / parts).
  const std::size_t count = (n + k - 1) / k, left_count = count / 2;
  const std::size_t middle = begin + n * left_count / count;
  std::nth_element(members.begin() + begin, members.begin() + middle, members.begin() + end,
                   [&](uint32_t a, uint32_t b) {
                     const float pa = target.means[3 * a + axis], pb = target.means[3 * b + axis];
                     return pa < pb || (pa == pb && a < b);
                   });
  Split(target, members, begin, middle, k, parts);
  Split(target, members, middle, end, k, parts);
}

// The offset whose decoded mean is the target's, searching a few ulps
// around the quotient (the decoder's product and sum each round); the
// closest when none is exact. *error: |decoded - mean|.
float ExactOffset(float anchor, float mean, float log_scale, float* error) {
  const float scale = std::exp(log_scale);
  const float first = static_cast<float>((double(mean) - double(anchor)) / double(scale));
  float best = first, best_error = std::abs(DecodedMean(anchor, first, log_scale) - mean);
  float up = first, down = first;
  for (int step = 0; step < 16 && best_error > 0.0f; ++step) {
    up = std::nextafter(up, std::numeric_limits<float>::infinity());
    down = std::nextafter(down, -std::numeric_limits<float>::infinity());
    for (float candidate : {up, down}) {
      const float e = std::abs(DecodedMean(anchor, candidate, log_scale) - mean);
      if (e < best_error) best = candidate, best_error = e;
    }
  }
  *error = best_error;
  return best;
}

// Members whose coordinate c no offset reproduces from this anchor coordinate.
int InexactMembers(const GaussianCloud& target, const uint32_t* members, std::size_t n, int c, float anchor,
                   float log_scale) {
  int inexact = 0;
  for (std::size_t m = 0; m < n; ++m) {
    float error = 0;
    ExactOffset(anchor, target.means[3 * members[m] + c], log_scale, &error);
    inexact += error > 0.0f;
  }
  return inexact;
}

// Where the anchor's coordinate is tiny next to its members' offsets (a
// surface through a world axis plane), the decoder's sum rounds too coarsely
// for some member: the anchor on the plane, or moved by a few ulps (a shared
// coordinate), usually makes every member exact.
float NudgedAnchor(const GaussianCloud& target, const uint32_t* members, std::size_t n, int c, float anchor,
                   float spread, float log_scale) {
  float best = anchor;
  int best_inexact = InexactMembers(target, members, n, c, anchor, log_scale);
  // On the plane itself the sum is the product: exact far more often.
  if (best_inexact > 0 && std::abs(anchor) < spread) {
    const int inexact = InexactMembers(target, members, n, c, 0.0f, log_scale);
    if (inexact < best_inexact) best = 0.0f, best_inexact = inexact;
  }
  float up = best, down = best;
  for (int step = 0; step < 32 && best_inexact > 0; ++step) {
    up = std::nextafter(up, std::numeric_limits<float>::infinity());
    down = std::nextafter(down, -std::numeric_limits<float>::infinity());
    for (float candidate : {up, down}) {
      const int inexact = InexactMembers(target, members, n, c, candidate, log_scale);
      if (inexact < best_inexact) best = candidate, best_inexact = inexact;
    }
  }
  return best;
}

// One anchor from its members: centroid, s[0:3] from the spread (3 exp(s)
// covers the members' 3-sigma extents, so that the prefilter passes the
// anchor wherever a member shows), s[3:6] above the largest member scale.
void PlaceAnchor(const GaussianCloud& target, const uint32_t* members, std::size_t n, AnchorLayout* layout) {
  const std::size_t a = layout->num_anchors(), k = layout->n_offsets;
  double centroid[3] = {0, 0, 0};
  for (std::size_t m = 0; m < n; ++m)
    for (int c = 0; c < 3; ++c) centroid[c] += target.means[3 * members[m] + c];
  float anchor[3], spread[3] = {0, 0, 0}, largest[3], sigma = 0;
  std::fill(largest, largest + 3, -std::numeric_limits<float>::infinity());
  for (int c = 0; c < 3; ++c) anchor[c] = static_cast<float>(centroid[c] / double(n));
  for (std::size_t m = 0; m < n; ++m) {
    const uint32_t i = members[m];
    for (int c = 0; c < 3; ++c) {
      spread[c] = std::max(spread[c], std::abs(target.means[3 * i + c] - anchor[c]));
      largest[c] = std::max(largest[c], target.log_scales[3 * i + c]);
      sigma = std::max(sigma, std::exp(target.log_scales[3 * i + c]));
    }
  }
  float s[6];
  for (int c = 0; c < 3; ++c) {
    s[c] = std::log(std::max(0.5f * spread[c] + sigma, 1e-6f));
    s[3 + c] = largest[c] + 0.5f;  // sigmoid(cov) = exp(member - s) <= 0.61
    anchor[c] = NudgedAnchor(target, members, n, c, anchor[c], spread[c], s[c]);
  }
  layout->anchors.insert(layout->anchors.end(), anchor, anchor + 3);
  layout->scalings.insert(layout->scalings.end(), s, s + 6);
  layout->offsets.resize(3 * (a + 1) * k, 0.0f);
  layout->members.resize((a + 1) * k, -1);
  for (std::size_t m = 0; m < n; ++m) {
    const uint32_t i = members[m];
    float worst = 0;
    for (int c = 0; c < 3; ++c) {
      float error = 0;
      layout->offsets[(a * k + m) * 3 + c] = ExactOffset(anchor[c], target.means[3 * i + c], s[c], &error);
      worst = std::max(worst, error);
    }
    layout->means_not_exact += worst > 0.0f;
    layout->max_mean_error = std::max(layout->max_mean_error, double(worst));
    layout->members[a * k + m] = static_cast<int32_t>(i);
  }
}

}  // namespace

float DecodedMean(float anchor, float offset, float log_scale) { return anchor + offset * std::exp(log_scale); }

double ChooseVoxelSize(const GaussianCloud& target, double members) {
  float lo[3], hi[3];
  std::fill(lo, lo + 3, std::numeric_limits<float>::infinity());
  std::fill(hi, hi + 3, -std::numeric_limits<float>::infinity());
  for (std::size_t i = 0; i < target.size(); ++i)
    for (int c = 0; c < 3; ++c) {
      lo[c] = std::min(lo[c], target.means[3 * i + c]);
      hi[c] = std::max(hi[c], target.means[3 * i + c]);
    }
  const double extent = std::max({double(hi[0] - lo[0]), double(hi[1] - lo[1]), double(hi[2] - lo[2]), 1e-6});
  // Occupancy grows with the edge (not strictly, but enough for a bisection).
  double log_lo = std::log(extent * 1e-6), log_hi = std::log(extent * 2.0);
  for (int step = 0; step < 40; ++step) {
    const double middle = 0.5 * (log_lo + log_hi);
    const double occupancy = double(target.size()) / double(OccupiedVoxels(target, std::exp(middle)));
    (occupancy < members ? log_lo : log_hi) = middle;
  }
  return std::exp(0.5 * (log_lo + log_hi));
}

AnchorLayout BuildAnchorLayout(const GaussianCloud& target, double voxel_size, int k) {
  AnchorLayout layout;
  layout.voxel_size = voxel_size;
  layout.n_offsets = k;
  const auto keyed = SortedByVoxel(target, voxel_size);
  std::vector<uint32_t> members(keyed.size());
  for (std::size_t i = 0; i < keyed.size(); ++i) members[i] = keyed[i].second;
  std::vector<std::pair<std::size_t, std::size_t>> parts;
  for (std::size_t begin = 0; begin < keyed.size();) {
    std::size_t end = begin + 1;
    while (end < keyed.size() && keyed[end].first == keyed[begin].first) ++end;
    layout.split_voxels += end - begin > static_cast<std::size_t>(k);
    Split(target, members, begin, end, k, &parts);
    begin = end;
  }
  for (const auto& [begin, end] : parts) {
    // Slots in target order within the anchor.
    std::sort(members.begin() + begin, members.begin() + end);
    PlaceAnchor(target, members.data() + begin, end - begin, &layout);
  }
  return layout;
}

ScaffoldGsModel InitialModel(const AnchorLayout& layout, const ScaffoldGsConfig& config, int num_views,
                             std::uint64_t seed, double feature_sigma) {
  ScaffoldGsModel model;
  model.config = config;
  model.config.voxel_size = layout.voxel_size;
  model.anchors = layout.anchors;
  model.offsets = layout.offsets;
  model.scalings = layout.scalings;
  InitialiseScaffoldParameters(num_views, seed, feature_sigma, &model);
  return model;
}

}  // namespace ugs::distill_internal
