#include "ugs/fixtures/uncertainty_evidence.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <stdexcept>

#include "ugs/formats/camera_set.h"
#include "ugs/formats/map_file.h"
#include "ugs/formats/splat_io.h"
#include "ugs/mapper/bake.h"
#include "ugs/render/rasterizer.h"
#include "ugs/render/uncertainty_render.h"

namespace ugs {
namespace {

namespace fs = std::filesystem;

// The --small scene at 160 x 120 (the bake at the same width): the issue's
// experiment at test size. One run is shared by the tests below.
UncertaintyEvidenceOptions TestOptions() {
  UncertaintyEvidenceOptions options = UncertaintyEvidenceOptions::Small();
  options.scene.width = 160;
  options.scene.height = 120;
  options.fisher_width = 0;
  return options;
}

class UncertaintyEvidenceTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { evidence_ = new UncertaintyEvidence(RunUncertaintyEvidence(TestOptions())); }
  static void TearDownTestSuite() {
    delete evidence_;
    evidence_ = nullptr;
  }
  static UncertaintyEvidence* evidence_;
};
UncertaintyEvidence* UncertaintyEvidenceTest::evidence_ = nullptr;

TEST_F(UncertaintyEvidenceTest, TheBakeLeavesTheRegionToOneOrTwoGrazingViewsAndTheRestToTenOrMore) {
  const UncertaintyEvidence& e = *evidence_;
  const UncertaintyEvidenceOptions options = TestOptions();
  ASSERT_GE(e.grazing_views.size(), 1u);
  ASSERT_LE(e.grazing_views.size(), 2u);
  for (const EvidenceGrazingView& view : e.grazing_views) {
    EXPECT_LT(view.angle_degrees, options.grazing_degrees);
    // Normal distances: about across the room, not a close-up.
    EXPECT_GT(view.distance, 1.5);
    EXPECT_TRUE(std::count(e.baked_views.begin(), e.baked_views.end(), view.index) == 1);
  }
  EXPECT_EQ(e.baked_views.size() + e.dropped_views.size(), e.scene.training_views.images.size());
  // The dropped views are the loop views that see the region head-on: many.
  EXPECT_GE(e.dropped_views.size(), 10u);
  EXPECT_GE(e.region_gaussians, 100u);
  EXPECT_GE(e.region_seen_by_1_or_2, 0.95 * e.region_gaussians);
  EXPECT_GE(e.rest_well_seen, 0.8 * e.rest_seen);
  // The counts are those of the baked views.
  for (std::size_t i = 0; i < e.classes.size(); ++i) {
    if (e.classes[i] == EvidenceClass::kRegion) {
      ASSERT_GE(e.baked_view_counts[i], 1);
      ASSERT_LE(e.baked_view_counts[i], 2);
    }
    if (e.classes[i] == EvidenceClass::kWellSeen) {
      ASSERT_GE(e.baked_view_counts[i], options.well_seen_views);
    }
  }
}

// The criterion: mean rendered U (paper Eq. 7) over the poorly seen
// region at least 5x that over well-seen surfaces, from views not baked.
TEST_F(UncertaintyEvidenceTest, RenderedUncertaintyIsAtLeastFiveTimesHigherOverThePoorlySeenRegion) {
  const UncertaintyEvidence& e = *evidence_;
  EXPECT_GE(e.GaussianRatio(), 5.0);
  ASSERT_GE(e.views.size(), 5u);
  EXPECT_GE(e.PaperRatio(), 5.0);
  for (const EvidenceView& view : e.views) {
    EXPECT_GE(view.PaperRatio(), 5.0) << view.set << " view " << view.index;
    // Comparable depths: the ratio is not Eq. 7's depth factor.
    EXPECT_LT(view.region_depth, 2.0 * view.well_seen_depth) << view.set << " view " << view.index;
  }
  // The released rule (a log) ranks them the same way.
  EXPECT_GE(e.ReleasedGeometricRatio(), 5.0);
}

// The control: the same Gaussians, views and pixels with every training view
// baked. The region is then about as well constrained as the rest: what made
// the difference is the view set, not the region's texture or place.
TEST_F(UncertaintyEvidenceTest, BakedOverEveryViewTheRegionIsNotSingledOut) {
  const UncertaintyEvidence& e = *evidence_;
  EXPECT_LT(e.ControlGaussianRatio(), 2.0);
  EXPECT_LT(e.ControlPaperRatio(), 3.0);
  EXPECT_GT(e.PaperRatio(), 5.0 * e.ControlPaperRatio());
}

// The experiment's U is paper Eq. 7, U = (1/N) sum_i u_i d_i alpha_i T_i
// (docs/uncertainty.md): here recomposed from the definition, the view
// depths d_i computed in the test and the rasterizer's plain extra-channel
// composite (sum w e, tested against the reference renderer).
TEST_F(UncertaintyEvidenceTest, RenderedUncertaintyIsEq7FromItsDefinition) {
  const UncertaintyEvidence& e = *evidence_;
  const UncertaintyEvidenceOptions options = TestOptions();
  const EvidenceView& first = e.views.front();
  const PosedImage& view =
      (first.set == "query" ? e.scene.query_views : e.scene.training_views).images[first.index];
  const EvidenceRender rendered = RenderEvidenceView(e, view, options);
  const GaussianCloud& cloud = e.scene.clean;
  std::vector<float> u_depth(cloud.size());
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const Eigen::Vector3d mean(cloud.means[3 * i], cloud.means[3 * i + 1], cloud.means[3 * i + 2]);
    u_depth[i] = static_cast<float>(e.uncertainty[i] * (view.cam_from_world * mean).z());
  }
  const RenderResult composite =
      Render(cloud, view.camera, view.cam_from_world, SynthRenderOptions(options.scene), {1, u_depth.data()});
  ASSERT_EQ(rendered.paper.size(), composite.n_contrib.size());
  std::size_t covered = 0;
  for (std::size_t p = 0; p < rendered.paper.size(); ++p) {
    const uint32_t n = composite.n_contrib[p];
    const float expected = n ? composite.extra[p] / n : 0.f;
    ASSERT_NEAR(rendered.paper[p], expected, 1e-5f * std::abs(expected) + 1e-12f) << p;
    covered += n > 0;
  }
  EXPECT_GT(covered, rendered.paper.size() / 2);
}

// Information only adds up over views (H is a sum of squares per view), so
// u baked over every training view (the control) is at most u baked over
// the experiment's subset, Gaussian by Gaussian, and both at most 3 / lambda:
// invariants the bake does not use to compute u.
TEST_F(UncertaintyEvidenceTest, MoreViewsNeverRaiseTheBakedUncertainty) {
  const UncertaintyEvidence& e = *evidence_;
  const double lambda = TestOptions().lambda;
  ASSERT_EQ(e.control_uncertainty.size(), e.uncertainty.size());
  std::size_t lower = 0;
  for (std::size_t i = 0; i < e.uncertainty.size(); ++i) {
    ASSERT_LE(e.control_uncertainty[i], e.uncertainty[i] * (1 + 1e-5f)) << i;
    ASSERT_LE(e.uncertainty[i], 3.0 / lambda * (1 + 1e-6)) << i;
    lower += e.control_uncertainty[i] < 0.5f * e.uncertainty[i];
  }
  // The dropped views see the region head-on: its Gaussians gain the most.
  EXPECT_GE(lower, e.region_gaussians / 2);
}

TEST(UncertaintyEvidenceOptionsTest, ValidateNamesTheField) {
  UncertaintyEvidenceOptions options;
  EXPECT_EQ(options.Validate(), "");
  options.max_grazing_views = 3;
  EXPECT_NE(options.Validate().find("max_grazing_views"), std::string::npos);
  options = UncertaintyEvidenceOptions();
  options.grazing_degrees = 95;
  EXPECT_NE(options.Validate().find("grazing_degrees"), std::string::npos);
  options = UncertaintyEvidenceOptions();
  options.output = "normals";
  EXPECT_NE(options.Validate().find("normals"), std::string::npos);
  options = UncertaintyEvidenceOptions();
  options.region.box.max = options.region.box.min;
  EXPECT_NE(options.Validate().find("region"), std::string::npos);
  EXPECT_THROW(RunUncertaintyEvidence(options), std::invalid_argument);
}

TEST(UncertaintyEvidenceOptionsTest, ARegionWithoutGaussiansIsAnError) {
  UncertaintyEvidenceOptions options = TestOptions();
  options.scene.gaussian_spacing = 0.2;
  options.scene.num_training_views = 12;
  options.control = false;
  // In the middle of the room: nothing there.
  options.region.box = {Eigen::Vector3d(0.1, 0.1, 1.0), Eigen::Vector3d(0.2, 0.2, 1.1)};
  EXPECT_THROW(RunUncertaintyEvidence(options), std::runtime_error);
}

}  // namespace
}  // namespace ugs
