// The Scaffold-GS distiller on the built-in scene: the fitted model renders
// like its target, reproduces the target's means exactly and keeps spare
// slots masked; deterministic for any thread count; options and inputs
// validated; `ugs-map distill` end to end. The disabled Measure* tests give
// the figures on the --small and the full built-in scene.
#include "ugs/mapper/scaffold_distill.h"

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iostream>
#include <limits>
#include <sstream>

#include "ugs/formats/map_file.h"
#include "ugs/mapper/synth_scene.h"
#include "ugs/render/scaffold_decoder.h"
#include "ugs/render/view_gaussians.h"

namespace ugs {
namespace {

namespace fs = std::filesystem;

// The --small scene at 160 x 120 with 24 training views: ~24k Gaussians.
SynthSceneOptions TestSceneOptions() {
  SynthSceneOptions options = SynthSceneOptions::Small();
  options.width = 160;
  options.height = 120;
  options.num_training_views = 24;
  options.num_query_views = 6;
  return options;
}

const SynthScene& TestScene() {
  static const SynthScene scene = MakeSynthScene(TestSceneOptions());
  return scene;
}

ScaffoldDistillOptions TestDistillOptions(const SynthSceneOptions& scene) {
  ScaffoldDistillOptions options;
  options.iterations = 1000;
  options.render = SynthRenderOptions(scene);
  return options;
}

// The fit of the test scene, once per process.
struct Fitted {
  ScaffoldGsModel model;
  ScaffoldDistillReport report;
};
const Fitted& TestFit() {
  static const Fitted fitted = [] {
    Fitted f;
    const SynthScene& scene = TestScene();
    f.model = DistillScaffold(scene.clean, scene.training_views.images, TestDistillOptions(TestSceneOptions()),
                              &f.report);
    std::cout << "[distill] test scene: " << DescribeScaffoldDistillReport(f.report) << "\n";
    return f;
  }();
  return fitted;
}

TEST(ScaffoldDistill, RendersLikeTheTarget) {
  const Fitted& fit = TestFit();
  EXPECT_EQ(fit.model.Validate(), "");
  EXPECT_EQ(fit.report.renders.num_views, 24);
  // Measured (1000 iterations): 32.3 dB mean, 29.9 min at the training
  // views; 31.6 and 29.0 at the query views.
  EXPECT_GT(fit.report.renders.psnr_mean, 30.0);
  EXPECT_GT(fit.report.renders.psnr_min, 27.5);
  EXPECT_EQ(fit.report.members_masked, 0u);
  const SynthScene& scene = TestScene();
  const ScaffoldRenderComparison query =
      EvaluateScaffoldRenders(fit.model, scene.clean, scene.query_views.images, SynthRenderOptions(TestSceneOptions()));
  std::cout << "[distill] test scene query views: " << query.psnr_mean << " dB mean, " << query.psnr_min << " min\n";
  EXPECT_EQ(query.num_views, 6);
  EXPECT_GT(query.psnr_mean, 29.5);
  EXPECT_GT(query.psnr_min, 27.0);
}

TEST(ScaffoldDistill, AnchorsHoldAtMostKMembersEachWithItsExactMean) {
  const Fitted& fit = TestFit();
  const SynthScene& scene = TestScene();
  const std::size_t k = fit.model.config.n_offsets;
  EXPECT_EQ(fit.report.num_target_gaussians, scene.clean.size());
  EXPECT_GE(fit.report.num_anchors * k, scene.clean.size());
  EXPECT_LE(fit.report.mean_members, double(k));
  EXPECT_GT(fit.report.mean_members, 0.4 * double(k));  // the voxel size aims at k per voxel before splits
  // Bit for bit where the decoder's float sum can land on the mean; the rest
  // (coordinates near a world axis plane, where the anchor's ulp is coarser
  // than the mean's) within an ulp.
  EXPECT_LT(fit.report.means_not_exact, scene.clean.size() / 50);
  EXPECT_LT(fit.report.max_mean_error, 1e-6);
  EXPECT_EQ(fit.model.config.voxel_size, fit.report.voxel_size);
  // Every decoded Gaussian at every training view sits on a target mean:
  // members reproduce theirs, and no spare slot shows.
  std::vector<std::array<float, 3>> target_means(scene.clean.size());
  for (std::size_t i = 0; i < scene.clean.size(); ++i)
    target_means[i] = {scene.clean.means[3 * i], scene.clean.means[3 * i + 1], scene.clean.means[3 * i + 2]};
  std::sort(target_means.begin(), target_means.end());
  const auto nearest_error = [&](const std::array<float, 3>& p) {
    double best = std::numeric_limits<double>::infinity();
    auto it = std::lower_bound(target_means.begin(), target_means.end(), std::array<float, 3>{p[0] - 1e-7f, -1e30f, -1e30f});
    for (; it != target_means.end() && (*it)[0] <= p[0] + 1e-7f; ++it)
      best = std::min(best, double(std::max({std::abs((*it)[0] - p[0]), std::abs((*it)[1] - p[1]),
                                             std::abs((*it)[2] - p[2])})));
    return best;
  };
  ScaffoldDecoder decoder;
  GaussianCloud cloud;
  std::vector<uint32_t> elements;
  std::size_t decoded = 0, inexact = 0;
  double worst = 0;
  for (const PosedImage& view : scene.training_views.images) {
    decoder.Decode(fit.model, view.camera, view.cam_from_world, DecodeOptionsFor(SynthRenderOptions(TestSceneOptions())),
                   &cloud, &elements);
    for (std::size_t i = 0; i < cloud.size(); ++i, ++decoded) {
      const double error = nearest_error({cloud.means[3 * i], cloud.means[3 * i + 1], cloud.means[3 * i + 2]});
      inexact += error > 0;
      worst = std::max(worst, error);
    }
  }
  EXPECT_GT(decoded, 0u);
  EXPECT_LE(worst, fit.report.max_mean_error);
  EXPECT_LT(inexact, decoded / 50);
  EXPECT_EQ(fit.report.spare_slots_kept, 0u);
}

TEST(ScaffoldDistill, IdenticalForAnyThreadCount) {
  const SynthScene& scene = TestScene();
  ScaffoldDistillOptions options = TestDistillOptions(TestSceneOptions());
  options.iterations = 40;
  options.evaluation_stride = 0;
  options.num_threads = 1;
  const ScaffoldGsModel one = DistillScaffold(scene.clean, scene.training_views.images, options);
  options.num_threads = 2;
  const ScaffoldGsModel two = DistillScaffold(scene.clean, scene.training_views.images, options);
  EXPECT_TRUE(one == two);
  options.seed = 2;
  const ScaffoldGsModel other = DistillScaffold(scene.clean, scene.training_views.images, options);
  EXPECT_FALSE(one == other);
}

TEST(ScaffoldDistill, ValidatesOptionsAndInputs) {
  const SynthScene& scene = TestScene();
  const auto throws = [&](const std::function<void(ScaffoldDistillOptions&)>& edit, const std::string& field) {
    ScaffoldDistillOptions options = TestDistillOptions(TestSceneOptions());
    edit(options);
    EXPECT_NE(options.Validate().find(field), std::string::npos) << options.Validate();
    try {
      DistillScaffold(scene.clean, scene.training_views.images, options);
      ADD_FAILURE() << "no throw for " << field;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(field), std::string::npos) << e.what();
    }
  };
  throws([](ScaffoldDistillOptions& o) { o.iterations = -1; }, "iterations");
  throws([](ScaffoldDistillOptions& o) { o.voxel_size = -0.1; }, "voxel_size");
  throws([](ScaffoldDistillOptions& o) { o.feature_lr = 0; }, "feature_lr");
  throws([](ScaffoldDistillOptions& o) { o.mlp_lr_final = std::nan(""); }, "mlp_lr_final");
  throws([](ScaffoldDistillOptions& o) { o.colour_weight = -1; }, "colour_weight");
  throws([](ScaffoldDistillOptions& o) { o.config.feat_dim = 0; }, "config");
  throws([](ScaffoldDistillOptions& o) { o.render.background[1] = 1.0f; }, "background");
  throws([](ScaffoldDistillOptions& o) { o.num_threads = -2; }, "num_threads");
  throws([](ScaffoldDistillOptions& o) { o.evaluation_stride = -1; }, "evaluation_stride");
  const ScaffoldDistillOptions ok = TestDistillOptions(TestSceneOptions());
  EXPECT_EQ(ok.Validate(), "");
  EXPECT_THROW(DistillScaffold(GaussianCloud{}, scene.training_views.images, ok), std::invalid_argument);
  EXPECT_THROW(DistillScaffold(scene.clean, {}, ok), std::invalid_argument);
  GaussianCloud broken = scene.clean;
  broken.means[4] = std::nanf("");
  EXPECT_THROW(DistillScaffold(broken, scene.training_views.images, ok), std::invalid_argument);
}

// A given voxel size is used as given; other configs shape the model.
TEST(ScaffoldDistill, TakesTheVoxelSizeAndConfig) {
  const SynthScene& scene = TestScene();
  ScaffoldDistillOptions options = TestDistillOptions(TestSceneOptions());
  options.iterations = 5;
  options.evaluation_stride = 0;
  options.voxel_size = 0.3;
  options.config.feat_dim = 16;
  options.config.n_offsets = 6;
  options.config.use_feat_bank = true;
  options.config.add_color_dist = true;
  options.config.appearance_dim = 4;
  ScaffoldDistillReport report;
  const ScaffoldGsModel model = DistillScaffold(scene.clean, scene.training_views.images, options, &report);
  EXPECT_EQ(model.Validate(), "");
  EXPECT_EQ(model.config.voxel_size, 0.3);
  EXPECT_EQ(model.config.n_offsets, 6);
  EXPECT_EQ(model.num_appearance_embeddings, int(scene.training_views.images.size()));
  EXPECT_LE(report.mean_members, 6.0);
  EXPECT_GT(report.num_split_voxels, 0u);  // 30 cm voxels hold far more than 6
  EXPECT_LT(report.max_mean_error, 1e-6);
}

// ---------------------------------------------------------------------------
// ugs-map distill, end to end (a missing program fails: mapper_tests depends on it).

fs::path UgsMap() { return fs::read_symlink("/proc/self/exe").parent_path().parent_path() / "mapper" / "ugs-map"; }

std::string ReadText(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream out;
  out << in.rdbuf();
  return out.str();
}

int RunUgsMap(const std::string& args, const fs::path& work, std::string* out, std::string* err) {
  const std::string command = "'" + UgsMap().string() + "' " + args + " >'" + (work / "out.txt").string() + "' 2>'" +
                              (work / "err.txt").string() + "'";
  const int status = std::system(command.c_str());
  *out = ReadText(work / "out.txt");
  *err = ReadText(work / "err.txt");
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

TEST(DistillCommand, WritesAScaffoldMapFile) {
  ASSERT_TRUE(fs::exists(UgsMap())) << UgsMap() << " is not built";  // mapper_tests depends on it
  const fs::path work = fs::temp_directory_path() / ("ugs_distill_cli_" + std::to_string(::getpid()));
  fs::create_directories(work);
  WriteSynthScene((work / "scene").string(), TestSceneOptions());
  const std::string map = (work / "scene" / "map.ply").string();
  const std::string cams = (work / "scene" / "train" / "transforms.json").string();
  const std::string vdb = (work / "distilled.vdb").string();
  std::string out, err;
  ASSERT_EQ(RunUgsMap("distill --map '" + map + "' --cameras '" + cams + "' --out '" + vdb +
                    "' --iterations 30 --seed 3 --threads 2 --voxel-size 0.2",
                work, &out, &err),
            0)
      << err;
  EXPECT_EQ(std::count(out.begin(), out.end(), '\n'), 1) << out;
  EXPECT_NE(out.find("anchors"), std::string::npos) << out;
  EXPECT_NE(out.find(vdb), std::string::npos) << out;
  const UncertaintyMap written = ReadMapFile(vdb);
  const ScaffoldGsModel* model = std::get_if<ScaffoldGsModel>(&written.model);
  ASSERT_NE(model, nullptr);
  EXPECT_EQ(model->config.voxel_size, 0.2);
  EXPECT_TRUE(written.uncertainty.empty());
  EXPECT_EQ(written.provenance.source, map);
  EXPECT_EQ(written.provenance.source_format, "3dgs-ply");
  EXPECT_EQ(written.provenance.created_by, "ugs-map distill");
  EXPECT_FALSE(written.provenance.created_at.empty());

  // A Scaffold-GS map is not a target: one clear line, exit 1.
  EXPECT_EQ(RunUgsMap("distill --map '" + vdb + "' --cameras '" + cams + "' --out '" + (work / "again.vdb").string() + "'",
                work, &out, &err),
            1);
  EXPECT_NE(err.find("not explicit Gaussians"), std::string::npos) << err;
  EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
  EXPECT_NE(RunUgsMap("distill --map '" + map + "' --cameras '" + cams + "' --out '" + vdb + "' --iterations -3", work, &out,
                &err),
            0);
  fs::remove_all(work);
}

// ---------------------------------------------------------------------------
// Measurements (run with --gtest_also_run_disabled_tests): the default
// options on the --small and the full built-in scene, fitted at their
// training views, PSNR also at the query views.

void Measure(const SynthSceneOptions& scene_options, const char* name) {
  const SynthScene scene = MakeSynthScene(scene_options);
  ScaffoldDistillOptions options;
  options.render = SynthRenderOptions(scene_options);
  if (const char* iterations = std::getenv("UGS_DISTILL_ITERATIONS")) options.iterations = std::atoi(iterations);
  ScaffoldDistillReport report;
  const ScaffoldGsModel model = DistillScaffold(scene.clean, scene.training_views.images, options, &report);
  const ScaffoldRenderComparison query =
      EvaluateScaffoldRenders(model, scene.clean, scene.query_views.images, options.render);
  std::cout << "[distill] " << name << ": " << DescribeScaffoldDistillReport(report) << "\n[distill] " << name
            << " query views: PSNR " << query.psnr_mean << " dB mean (" << query.psnr_min << ".." << query.psnr_max
            << ") in " << query.seconds << " s\n";
}

TEST(ScaffoldDistill, DISABLED_MeasureSmallScene) { Measure(SynthSceneOptions::Small(), "--small scene"); }
TEST(ScaffoldDistill, DISABLED_MeasureFullScene) { Measure(SynthSceneOptions(), "full scene"); }

}  // namespace
}  // namespace ugs
