#include <gtest/gtest.h>

#include <cmath>

#include "ugs/query_sets/prior_errors.h"

namespace ugs {
namespace {

TEST(SyntheticPriorErrors, HaveTheRequestedMediansAndAreSeeded) {
  const PriorErrorDistribution d = SyntheticPriorErrors(0.03, 1.0, 4000, 7);
  ASSERT_EQ(d.errors.size(), 4000u);
  const ErrorStats s = d.Stats();
  EXPECT_NEAR(s.median_translation_m, 0.03, 0.003);
  EXPECT_NEAR(s.median_rotation_deg, 1.0, 0.1);
  // Log-sigma 0.8: p90 / median = exp(1.2816 * 0.8) = 2.79.
  EXPECT_NEAR(s.p90_translation_m / s.median_translation_m, 2.79, 0.3);
  for (const PriorError& e : d.errors) EXPECT_FALSE(e.has_direction);
  const PriorErrorDistribution again = SyntheticPriorErrors(0.03, 1.0, 4000, 7);
  EXPECT_EQ(again.errors[123].translation_m, d.errors[123].translation_m);
  EXPECT_NE(SyntheticPriorErrors(0.03, 1.0, 4000, 8).errors[123].translation_m, d.errors[123].translation_m);
  EXPECT_THROW(SyntheticPriorErrors(0.0, 1.0, 10, 1), std::invalid_argument);
  EXPECT_THROW(SyntheticPriorErrors(0.03, 1.0, 0, 1), std::invalid_argument);
}

TEST(SyntheticPriorErrors, DrawnPriorsCarryTheMagnitudes) {
  const PriorErrorDistribution d = SyntheticPriorErrors(0.05, 2.0, 50, 1);
  const Rigid3d truth = CamFromWorldLookingAt({1, 2, 1.5}, {0, 0, 1}, {0, 0, 1});
  for (uint64_t q = 0; q < 20; ++q) {
    const DrawnPrior p = DrawPrior(d, truth, q, 0, DrawOptions{});
    const PriorError& e = d.errors[p.error_index];
    EXPECT_NEAR((CameraCentreInWorld(p.cam_from_world) - CameraCentreInWorld(truth)).norm(), e.translation_m, 1e-9);
    EXPECT_NEAR(p.cam_from_world.rotation.angularDistance(truth.rotation) * 180 / M_PI, e.rotation_deg, 1e-6);
  }
}

}  // namespace
}  // namespace ugs
