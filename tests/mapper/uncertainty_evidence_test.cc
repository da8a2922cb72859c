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

// The experiment renders U as the runtime does, and bakes as ugs-map bake.
TEST_F(UncertaintyEvidenceTest, UsesTheProductsBakeAndUncertaintyRender) {
  const UncertaintyEvidence& e = *evidence_;
  const UncertaintyEvidenceOptions options = TestOptions();
  const EvidenceView& first = e.views.front();
  const PosedImage& view =
      (first.set == "query" ? e.scene.query_views : e.scene.training_views).images[first.index];
  const EvidenceRender rendered = RenderEvidenceView(e, view, options);
  Renderer renderer;
  RenderResult render;
  std::vector<float> paper, released;
  RenderWithUncertainty(renderer, e.scene.clean, e.uncertainty, view.camera, view.cam_from_world,
                        SynthRenderOptions(options.scene), UncertaintyComposite::kPaperEq7, &render, &paper);
  RenderWithUncertainty(renderer, e.scene.clean, e.uncertainty, view.camera, view.cam_from_world,
                        SynthRenderOptions(options.scene), UncertaintyComposite::kReleasedCode, &render, &released);
  ASSERT_EQ(paper.size(), rendered.paper.size());
  for (std::size_t p = 0; p < paper.size(); ++p) {
    ASSERT_NEAR(rendered.paper[p], paper[p], 1e-5f * std::abs(paper[p]) + 1e-12f) << p;
    ASSERT_NEAR(rendered.released[p], released[p], 1e-4f) << p;
  }

  // ugs-map bake over the same views (written as files) bakes the same u.
  const fs::path dir = fs::temp_directory_path() / ("ugs_evidence_test_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  CameraSet baked;
  for (int v : e.baked_views) baked.images.push_back(e.scene.training_views.images[v]);
  BakeOptions bake;
  bake.map_path = (dir / "map.ply").string();
  bake.cameras_path = (dir / "train.json").string();
  bake.output_path = (dir / "map.vdb").string();
  bake.width = 0;
  WriteInriaPly(bake.map_path, e.scene.clean);
  WriteTransformsJson(bake.cameras_path, baked);
  Bake(bake);
  const UncertaintyMap map = ReadMapFile(bake.output_path);
  fs::remove_all(dir);
  // Same views, same Fisher, same reduction: the same floats.
  EXPECT_EQ(map.uncertainty, e.uncertainty);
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
