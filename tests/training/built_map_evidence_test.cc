// The uncertainty-evidence experiment on a map other than the scene's clean
// cloud (UncertaintyEvidenceOptions::build_map): a Scaffold-GS model, as
// ugs-uncertainty-evidence --model trained measures a trained one. Here the
// model is the trainer's initial one (anchors from the clean means, untrained
// MLPs): these tests check the plumbing (classes, bake, render), not the
// contrast, which needs a trained map and is a bench (docs/uncertainty.md).
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <limits>
#include <stdexcept>

#include "ugs/formats/camera_set.h"
#include "ugs/formats/map_file.h"
#include "ugs/mapper/bake.h"
#include "ugs/fixtures/uncertainty_evidence.h"
#include "ugs/render/view_gaussians.h"
#include "ugs/training/scaffold_init.h"

namespace ugs {
namespace {

namespace fs = std::filesystem;

UncertaintyEvidenceOptions TestOptions() {
  UncertaintyEvidenceOptions options = UncertaintyEvidenceOptions::Small();
  options.scene.width = 160;
  options.scene.height = 120;
  options.fisher_width = 0;
  options.control = false;
  options.build_map = [](const SynthScene& scene, const std::vector<int>&) {
    std::vector<Eigen::Vector3d> points;
    for (std::size_t i = 0; i < scene.clean.size(); ++i)
      points.emplace_back(scene.clean.means[3 * i], scene.clean.means[3 * i + 1], scene.clean.means[3 * i + 2]);
    ScaffoldInitOptions init;
    init.config.voxel_size = 0.08;
    return InitialScaffoldModel(points, init, static_cast<int>(scene.training_views.images.size()));
  };
  return options;
}

class BuiltMapEvidenceTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { evidence_ = new UncertaintyEvidence(RunUncertaintyEvidence(TestOptions())); }
  static void TearDownTestSuite() {
    delete evidence_;
    evidence_ = nullptr;
  }
  static UncertaintyEvidence* evidence_;
};
UncertaintyEvidence* BuiltMapEvidenceTest::evidence_ = nullptr;

Eigen::Vector3d CentreOf(const ScaffoldGsModel& m, std::size_t e) {
  const std::size_t a = e / m.config.n_offsets;
  Eigen::Vector3d x;
  for (int c = 0; c < 3; ++c) x[c] = m.anchors[3 * a + c] + m.offsets[3 * e + c] * std::exp(m.scalings[6 * a + c]);
  return x;
}

// Each neural Gaussian takes the class of the nearest clean Gaussian (brute
// force here), by the experiment's rule restated: in the region and seen by
// 1-2 baked views, or outside and seen by >= 10; informed by a baked view.
TEST_F(BuiltMapEvidenceTest, NeuralGaussiansTakeTheClassOfTheSurfaceTheySitOn) {
  const UncertaintyEvidence& e = *evidence_;
  const UncertaintyEvidenceOptions options = TestOptions();
  ASSERT_TRUE(e.built_map.has_value());
  const ScaffoldGsModel& map = *e.built_map;
  ASSERT_EQ(e.classes.size(), map.num_neural_gaussians());
  ASSERT_EQ(e.uninformed.size(), map.num_neural_gaussians());
  const GaussianCloud& clean = e.scene.clean;
  std::size_t checked = 0, region = 0, well_seen = 0;
  for (std::size_t el = 0; el < e.classes.size(); el += 7, ++checked) {
    const Eigen::Vector3d x = CentreOf(map, el);
    double best = std::numeric_limits<double>::infinity();
    std::size_t nearest = 0;
    for (std::size_t i = 0; i < clean.size(); ++i) {
      const double d = (Eigen::Vector3d(clean.means[3 * i], clean.means[3 * i + 1], clean.means[3 * i + 2]) - x).norm();
      if (d < best) best = d, nearest = i;
    }
    EvidenceClass expected = EvidenceClass::kOther;
    if (best <= options.surface_distance) {
      const Eigen::Vector3d m(clean.means[3 * nearest], clean.means[3 * nearest + 1], clean.means[3 * nearest + 2]);
      const int baked = e.baked_view_counts[nearest];
      const bool informed = !e.uninformed[el];
      if (options.region.box.Contains(m))
        expected = informed && baked >= 1 && baked <= 2 ? EvidenceClass::kRegion : EvidenceClass::kRegionOther;
      else if (informed && baked >= options.well_seen_views)
        expected = EvidenceClass::kWellSeen;
    }
    ASSERT_EQ(int(e.classes[el]), int(expected)) << "neural Gaussian " << el << " at " << best << " m";
    region += expected == EvidenceClass::kRegion;
    well_seen += expected == EvidenceClass::kWellSeen;
  }
  // Both sides are populated, so the ratios below measure something.
  EXPECT_GT(region, 10u);
  EXPECT_GT(well_seen, 100u);
  EXPECT_GT(e.map_region_elements, 7 * 10u);
  EXPECT_GT(e.views.size(), 0u);
  EXPECT_GT(e.region_u, 0.0);
  EXPECT_GT(e.well_seen_u, 0.0);
}

// Uninformed means the offset has no information: u = 1 / lambda for each of
// its three coordinates at least. (An informed one may come close: an offset
// with a little information.)
TEST_F(BuiltMapEvidenceTest, UninformedNeuralGaussiansHaveTheDampingsVariance) {
  const UncertaintyEvidence& e = *evidence_;
  const double lambda = TestOptions().lambda;
  std::size_t uninformed = 0;
  for (std::size_t el = 0; el < e.uncertainty.size(); ++el) {
    uninformed += e.uninformed[el];
    if (e.uninformed[el]) {
      ASSERT_GE(e.uncertainty[el], 0.999 * 3 / lambda) << el;
    }
  }
  EXPECT_EQ(uninformed, e.map_uninformed_elements);
  EXPECT_GT(uninformed, 0u);
  EXPECT_LT(uninformed, e.uncertainty.size());
}

// The map measured is rendered as the runtime renders it and baked as
// ugs-map bake bakes it.
TEST_F(BuiltMapEvidenceTest, UsesTheProductsBakeAndRendererForTheBuiltMap) {
  const UncertaintyEvidence& e = *evidence_;
  const UncertaintyEvidenceOptions options = TestOptions();
  const EvidenceView& first = e.views.front();
  const PosedImage& view = (first.set == "query" ? e.scene.query_views : e.scene.training_views).images[first.index];
  const EvidenceRender rendered = RenderEvidenceView(e, view, options);
  MapRenderer renderer;
  RenderResult render;
  std::vector<float> paper;
  const SplatModel model = *e.built_map;
  renderer.RenderWithUncertainty(model, e.uncertainty, view.camera, view.cam_from_world,
                                 SynthRenderOptions(options.scene), UncertaintyComposite::kPaperEq7, &render, &paper);
  ASSERT_EQ(paper.size(), rendered.paper.size());
  for (std::size_t p = 0; p < paper.size(); ++p)
    ASSERT_NEAR(rendered.paper[p], paper[p], 1e-5f * std::abs(paper[p]) + 1e-12f) << p;

  const fs::path dir = fs::temp_directory_path() / ("ugs_built_evidence_test_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  CameraSet baked;
  for (int v : e.baked_views) baked.images.push_back(e.scene.training_views.images[v]);
  UncertaintyMap written;
  written.model = *e.built_map;
  BakeOptions bake;
  bake.map_path = (dir / "built.vdb").string();
  bake.cameras_path = (dir / "train.json").string();
  bake.output_path = (dir / "baked.vdb").string();
  bake.width = 0;
  WriteMapFile(bake.map_path, written);
  WriteTransformsJson(bake.cameras_path, baked);
  Bake(bake);
  const UncertaintyMap map = ReadMapFile(bake.output_path);
  fs::remove_all(dir);
  EXPECT_EQ(map.uncertainty, e.uncertainty);
}

TEST(BuiltMapEvidenceOptionsTest, TheMeanBlockNeedsTheCleanCloud) {
  UncertaintyEvidenceOptions options = TestOptions();
  options.mean_block = true;
  EXPECT_NE(options.Validate().find("mean_block"), std::string::npos);
  EXPECT_THROW(RunUncertaintyEvidence(options), std::invalid_argument);
  options = TestOptions();
  options.surface_distance = 0;
  EXPECT_NE(options.Validate().find("surface_distance"), std::string::npos);
}

}  // namespace
}  // namespace ugs
