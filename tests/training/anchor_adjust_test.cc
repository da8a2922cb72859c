// Scaffold-GS's anchor growing and pruning rules (scaffold-gs.md section 4)
// on hand-made statistics, where the expected anchors follow from the rule.
#include "anchor_adjust.h"

#include <gtest/gtest.h>

#include "ugs/mapper/scaffold_model_init.h"

namespace ugs::training_internal {
namespace {

// Two anchors at the origin and at (1, 0, 0), k = 2, voxel 0.01, scalings 0
// (offsets in world units).
ScaffoldGsModel TwoAnchors() {
  ScaffoldGsModel m;
  m.config.feat_dim = 4;
  m.config.n_offsets = 2;
  m.config.voxel_size = 0.01;
  m.anchors = {0, 0, 0, 1, 0, 0};
  m.offsets.assign(12, 0.0f);
  m.scalings.assign(12, 0.0f);
  InitialiseScaffoldParameters(1, 0, 0.0, &m);
  m.features = {1, 2, 3, 4, 5, 6, 7, 8};
  return m;
}

AdjustParameters Parameters() {
  AdjustParameters p;
  p.check_interval = 10;  // ready: denom > 4; judged: demon > 8
  p.update_depth = 1;     // level 0 only: cells of 16 voxels = 0.16
  return p;
}

TEST(AnchorAdjust, GrowsOneAnchorPerNewCellWithTheParentsFeature) {
  ScaffoldGsModel m = TwoAnchors();
  m.offsets = {0.5f, 0, 0, /*slot 1*/ 0.01f, 0, 0, /*anchor 1*/ 0, 0.5f, 0, 0, 0, 0};
  AnchorStatistics stats;
  stats.Reset(2, 2);
  // Slot 0 (offset to (0.5, 0, 0)) and slot 2 (to (1, 0.5, 0)) are ready with a large gradient;
  // slot 1 moves within its own anchor's cell; slot 3 is not ready.
  for (int s : {0, 1, 2}) stats.offset_denom[s] = 5, stats.offset_gradient_accum[s] = 5 * 1e-3f;
  stats.offset_denom[3] = 4, stats.offset_gradient_accum[3] = 4 * 1.0f;
  // Level 0 keeps a candidate where U > 0.5: try seeds until both are kept.
  std::size_t added = 0, skipped = 0;
  for (int seed = 0; seed < 64 && added != 2; ++seed) {
    ScaffoldGsModel trial = TwoAnchors();
    trial.offsets = m.offsets;
    AnchorStatistics s = stats;
    added = GrowAnchors(Parameters(), CounterRandom(seed), &trial, &s, &skipped);
    if (added != 2) continue;
    ASSERT_EQ(trial.anchors.size(), 12u);
    // Cells of 0.16: round(0.5 / 0.16) = 3 -> 0.48; round(1 / 0.16) = 6 -> 0.96, round(0.5 / 0.16) = 3 -> 0.48.
    EXPECT_NEAR(trial.anchors[6], 0.48f, 1e-6);
    EXPECT_NEAR(trial.anchors[7], 0.0f, 1e-6);
    EXPECT_NEAR(trial.anchors[9], 0.96f, 1e-6);
    EXPECT_NEAR(trial.anchors[10], 0.48f, 1e-6);
    EXPECT_EQ(trial.features[8], 1.0f);   // anchor 0's feature
    EXPECT_EQ(trial.features[12], 5.0f);  // anchor 1's
    EXPECT_NEAR(trial.scalings[12], std::log(0.16f), 1e-6);
    EXPECT_EQ(trial.offsets.size(), 4u * 2 * 3);
    // Ready slots' statistics are reset; the unready one's kept; new ones zero.
    EXPECT_EQ(s.offset_denom[0], 0);
    EXPECT_EQ(s.offset_denom[3], 4);
    EXPECT_EQ(s.offset_denom.size(), 8u);
    EXPECT_EQ(s.anchor_demon.size(), 4u);
  }
  EXPECT_EQ(added, 2u);
}

TEST(AnchorAdjust, GradientsBelowTheThresholdGrowNothing) {
  ScaffoldGsModel m = TwoAnchors();
  m.offsets[0] = 0.5f;
  AnchorStatistics stats;
  stats.Reset(2, 2);
  stats.offset_denom[0] = 100;
  stats.offset_gradient_accum[0] = 100 * 1e-4f;  // mean 1e-4 < 2e-4
  std::size_t skipped = 0;
  for (int seed = 0; seed < 8; ++seed) {
    ScaffoldGsModel trial = m;
    AnchorStatistics s = stats;
    EXPECT_EQ(GrowAnchors(Parameters(), CounterRandom(seed), &trial, &s, &skipped), 0u);
  }
}

TEST(AnchorAdjust, ZeroSizeLevelsAreSkipped) {
  ScaffoldGsModel m = TwoAnchors();
  m.offsets[0] = 0.5f;
  AnchorStatistics stats;
  stats.Reset(2, 2);
  stats.offset_denom[0] = 100;
  stats.offset_gradient_accum[0] = 100 * 1.0f;
  AdjustParameters p = Parameters();
  p.update_depth = 3;
  p.update_init_factor = 4;  // GS-CPR's: level 2 has size 4 / 16 = 0
  std::size_t skipped = 0;
  for (int seed = 0; seed < 16; ++seed) {
    ScaffoldGsModel trial = m;
    AnchorStatistics s = stats;
    GrowAnchors(p, CounterRandom(seed), &trial, &s, &skipped);
    for (float v : trial.scalings) ASSERT_TRUE(std::isfinite(v));
  }
  EXPECT_GT(skipped, 0u);
}

TEST(AnchorAdjust, PrunesDimAnchorsSeenOftenEnough) {
  AnchorStatistics stats;
  stats.Reset(3, 2);
  stats.anchor_demon = {9, 9, 5};            // judged: > 8
  stats.opacity_accum = {0.01f, 1.0f, 0.0f};  // < 0.005 * demon = 0.045 prunes anchor 0
  std::size_t pruned = 0;
  const std::vector<uint8_t> keep = PruneMask(Parameters(), &stats, &pruned);
  EXPECT_EQ(keep, (std::vector<uint8_t>{0, 1, 1}));
  EXPECT_EQ(pruned, 1u);
  EXPECT_EQ(stats.anchor_demon, (std::vector<int32_t>{0, 0, 5}));  // judged ones reset
  ScaffoldGsModel m = TwoAnchors();
  m.anchors.insert(m.anchors.end(), {2, 0, 0});
  m.features.insert(m.features.end(), {9, 10, 11, 12});
  m.offsets.resize(18, 0.0f);
  m.scalings.resize(18, 0.0f);
  m.rotations.resize(12, 0.0f);
  m.opacity_logits.resize(3, 0.0f);
  KeepAnchors(keep, &m, &stats);
  EXPECT_EQ(m.anchors, (std::vector<float>{1, 0, 0, 2, 0, 0}));
  EXPECT_EQ(m.features, (std::vector<float>{5, 6, 7, 8, 9, 10, 11, 12}));
  EXPECT_EQ(stats.anchor_demon.size(), 2u);
}

TEST(AnchorAdjust, StatisticsUseNdcGradientsOfRenderedKeptSlots) {
  render_internal::ScaffoldViewActivations act;
  act.n_offsets = 2;
  act.visible = {1};
  act.opacity_pre = {0.5f, -0.2f};
  act.kept = {1, 0};
  act.kept_slots = {0};
  AnchorStatistics stats;
  stats.Reset(2, 2);
  AddStatistics(act, {3e-4f, 4e-4f}, {1}, 200, 100, &stats);
  EXPECT_NEAR(stats.opacity_accum[1], std::tanh(0.5f), 1e-7);  // negative opacities count 0
  EXPECT_EQ(stats.anchor_demon, (std::vector<int32_t>{0, 1}));
  // |(3e-4 * 100, 4e-4 * 50)| = |(0.03, 0.02)|
  EXPECT_NEAR(stats.offset_gradient_accum[2], std::hypot(0.03f, 0.02f), 1e-7);
  EXPECT_EQ(stats.offset_denom, (std::vector<int32_t>{0, 0, 1, 0}));
}

TEST(AnchorAdjust, ClampsTheGaussianScalesOnly) {
  ScaffoldGsModel m = TwoAnchors();
  std::fill(m.scalings.begin(), m.scalings.end(), 1.0f);
  ClampScalings(0.05, &m);
  for (int c = 0; c < 6; ++c) EXPECT_EQ(m.scalings[c], c < 3 ? 1.0f : 0.05f);
}

}  // namespace
}  // namespace ugs::training_internal
