// The trainer end to end on the small built-in scene: photos are renders of
// its clean map at a low resolution, the initial points a sample of its
// surface (as COLMAP points3D would be); held-out views are the scene's
// query views.
#include "ugs/training/scaffold_trainer.h"

#include <gtest/gtest.h>

#include <cstring>
#include <mutex>

#include "ugs/mapper/synth_scene.h"
#include "ugs/render/rasterizer.h"
#include "ugs/training/gaussian_trainer.h"
#include "ugs/training/scaffold_init.h"
#include "ugs/training/view_metrics.h"

namespace ugs {
namespace {

struct TrainingCase {
  std::vector<TrainingPhoto> train, test;
  std::vector<Eigen::Vector3d> points;
};

std::vector<TrainingPhoto> Photos(const GaussianCloud& map, const CameraSet& views, const PinholeCamera& camera) {
  std::vector<TrainingPhoto> photos;
  Renderer renderer;
  RenderResult result;
  for (const PosedImage& view : views.images) {
    renderer.Render(map, camera, view.cam_from_world, {}, {}, &result);
    TrainingPhoto photo;
    photo.name = view.name;
    photo.camera = camera;
    photo.cam_from_world = view.cam_from_world;
    photo.rgb = Image(camera.width, camera.height, 3);
    for (std::size_t e = 0; e < result.rgb.size(); ++e) photo.rgb.data[e] = std::clamp(result.rgb[e], 0.0f, 1.0f);
    photos.push_back(std::move(photo));
  }
  return photos;
}

const TrainingCase& Case() {
  static TrainingCase c;
  static std::once_flag once;
  std::call_once(once, [] {
    SynthSceneOptions options = SynthSceneOptions::Small();
    options.width = 80;
    options.height = 60;
    options.num_training_views = 30;
    options.num_query_views = 6;
    const SynthScene scene = MakeSynthScene(options);
    const PinholeCamera camera = SynthCamera(options);
    c.train = Photos(scene.clean, scene.training_views, camera);
    c.test = Photos(scene.clean, scene.query_views, camera);
    for (std::size_t i = 0; i < scene.clean.size(); i += 8)
      c.points.emplace_back(scene.clean.means[3 * i], scene.clean.means[3 * i + 1], scene.clean.means[3 * i + 2]);
  });
  return c;
}

ScaffoldGsModel InitialModel() {
  ScaffoldInitOptions init;
  init.config.voxel_size = 0;  // from the points' spacing
  return InitialScaffoldModel(Case().points, init, static_cast<int>(Case().train.size()));
}

ScaffoldTrainOptions ShortRun(int iterations) {
  ScaffoldTrainOptions o;
  o.iterations = iterations;
  o.min_update_interval = 10;
  o.seed = 3;
  return o;
}

bool SameBytes(const std::vector<float>& a, const std::vector<float>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0;
}

TEST(ScaffoldTrainer, LossFallsAndHeldOutPsnrRises) {
  ScaffoldGsModel model = InitialModel();
  const double before = EvaluateViews(SplatModel(model), Case().test, 0.2).mean_psnr;
  TrainSummary summary;
  TrainScaffold(Case().train, ShortRun(400), &model, &summary);
  const double after = EvaluateViews(SplatModel(model), Case().test, 0.2).mean_psnr;
  EXPECT_EQ(summary.iterations, 400);
  EXPECT_LT(summary.last_loss, 0.6 * summary.first_loss);
  EXPECT_GT(after, before + 4.0) << "held-out PSNR " << before << " -> " << after;
  EXPECT_GT(summary.adjusts, 0u);
  EXPECT_EQ(summary.final_elements, model.anchors.size() / 3);
  EXPECT_EQ(model.Validate(), "");
}

TEST(ScaffoldTrainer, SameSeedSameModelOnAnyThreadCount) {
  ScaffoldGsModel one = InitialModel(), again = InitialModel(), two = InitialModel();
  ScaffoldTrainOptions o = ShortRun(120);
  o.num_threads = 1;
  TrainScaffold(Case().train, o, &one);
  TrainScaffold(Case().train, o, &again);
  o.num_threads = 2;
  TrainScaffold(Case().train, o, &two);
  for (const ScaffoldGsModel* m : {&again, &two}) {
    EXPECT_TRUE(SameBytes(one.anchors, m->anchors));
    EXPECT_TRUE(SameBytes(one.offsets, m->offsets));
    EXPECT_TRUE(SameBytes(one.features, m->features));
    EXPECT_TRUE(SameBytes(one.scalings, m->scalings));
    EXPECT_TRUE(SameBytes(one.color_mlp.output.weight, m->color_mlp.output.weight));
  }
  ScaffoldGsModel other = InitialModel();
  o.seed = 4;
  TrainScaffold(Case().train, o, &other);
  EXPECT_FALSE(SameBytes(one.features, other.features));
}

// A checkpoint and a resumed run give the uninterrupted run's model.
TEST(ScaffoldTrainer, ResumingACheckpointGivesTheUninterruptedRun) {
  const ScaffoldTrainOptions o = ShortRun(160);
  ScaffoldGsModel straight = InitialModel();
  TrainScaffold(Case().train, o, &straight);
  ScaffoldGsModel first = InitialModel();
  TrainCallbacks callbacks;
  callbacks.checkpoint_every = 70;
  SplatModel saved;
  TrainState state;
  callbacks.checkpoint = [&](const SplatModel& m, const TrainState& s) {
    if (!state.model.empty()) return;  // keep the first one
    saved = m;
    state = s;
  };
  TrainScaffold(Case().train, o, &first, nullptr, callbacks);
  ASSERT_EQ(state.Ints("run.iteration", 1)[0], 70);
  ScaffoldGsModel resumed = std::get<ScaffoldGsModel>(saved);
  TrainSummary summary;
  TrainScaffold(Case().train, o, &resumed, &summary, {}, &state);
  EXPECT_EQ(summary.iterations, 160);
  EXPECT_TRUE(SameBytes(straight.anchors, resumed.anchors));
  EXPECT_TRUE(SameBytes(straight.features, resumed.features));
  EXPECT_TRUE(SameBytes(straight.offsets, resumed.offsets));
  EXPECT_TRUE(SameBytes(straight.color_mlp.output.weight, resumed.color_mlp.output.weight));
  TrainState wrong = state;
  wrong.model = "3dgs";
  ScaffoldGsModel again = std::get<ScaffoldGsModel>(saved);
  EXPECT_THROW(TrainScaffold(Case().train, o, &again, nullptr, {}, &wrong), std::invalid_argument);
  wrong = state;
  wrong.floats.erase("stats.opacity_accum");
  EXPECT_THROW(TrainScaffold(Case().train, o, &again, nullptr, {}, &wrong), std::invalid_argument);
}

TEST(GaussianTrainer, ResumingACheckpointGivesTheUninterruptedRun) {
  GaussianTrainOptions o;
  o.iterations = 120;
  o.min_densification_interval = 10;
  o.max_gaussians = 8000;
  GaussianCloud straight = InitialGaussians(Case().points, {}, 3), first = straight;
  TrainGaussians(Case().train, o, &straight);
  TrainCallbacks callbacks;
  callbacks.checkpoint_every = 50;
  SplatModel saved;
  TrainState state;
  callbacks.checkpoint = [&](const SplatModel& m, const TrainState& s) {
    if (state.model.empty()) saved = m, state = s;
  };
  TrainGaussians(Case().train, o, &first, nullptr, callbacks);
  GaussianCloud resumed = std::get<GaussianCloud>(saved);
  TrainGaussians(Case().train, o, &resumed, nullptr, {}, &state);
  EXPECT_TRUE(SameBytes(straight.means, resumed.means));
  EXPECT_TRUE(SameBytes(straight.sh, resumed.sh));
}

TEST(ScaffoldTrainer, TimeBudgetEndsTheRun) {
  ScaffoldGsModel model = InitialModel();
  ScaffoldTrainOptions o = ShortRun(1000000);
  o.time_budget_seconds = 1.5;
  TrainSummary summary;
  TrainScaffold(Case().train, o, &model, &summary);
  EXPECT_LT(summary.iterations, 1000000);
  EXPECT_GT(summary.iterations, 10);
  EXPECT_LT(summary.seconds, 3.0);
}

TEST(ScaffoldTrainer, ReportsProgress) {
  ScaffoldGsModel model = InitialModel();
  std::vector<TrainProgress> seen;
  TrainCallbacks callbacks;
  callbacks.progress = [&](const TrainProgress& p) { seen.push_back(p); };
  int snapshots = 0;
  callbacks.snapshot = [&](const SplatModel& m, const TrainProgress&) { snapshots += std::get<ScaffoldGsModel>(m).Validate().empty(); };
  callbacks.snapshot_every_seconds = 1e9;  // only the final one
  TrainScaffold(Case().train, ShortRun(30), &model, nullptr, callbacks);
  EXPECT_EQ(snapshots, 1);
  ASSERT_GE(seen.size(), 3u);
  EXPECT_EQ(seen[0].iteration, 10);
  EXPECT_EQ(seen.back().iteration, 30);
  EXPECT_DOUBLE_EQ(seen.back().progress, 1.0);
  EXPECT_GT(seen.back().psnr, 0.0);
  EXPECT_GT(seen.back().num_elements, 0u);
}

TEST(GaussianTrainer, LossFallsHeldOutPsnrRisesAndDensifies) {
  std::vector<Eigen::Vector3f> grey;
  GaussianCloud cloud = InitialGaussians(Case().points, grey, 3);
  const double before = EvaluateViews(SplatModel(cloud), Case().test, 0.2).mean_psnr;
  GaussianTrainOptions o;
  o.iterations = 400;
  o.min_densification_interval = 10;
  o.max_gaussians = 15000;
  o.seed = 3;
  TrainSummary summary;
  TrainGaussians(Case().train, o, &cloud, &summary);
  const double after = EvaluateViews(SplatModel(cloud), Case().test, 0.2).mean_psnr;
  EXPECT_LT(summary.last_loss, 0.6 * summary.first_loss);
  EXPECT_GT(after, before + 4.0) << "held-out PSNR " << before << " -> " << after;
  EXPECT_GT(summary.adjusts, 0u);
  EXPECT_EQ(summary.final_elements, cloud.size());
  EXPECT_LE(cloud.size(), 15000u);
  std::printf("3dgs: %zu -> %zu Gaussians, +%zu -%zu, %zu adjusts, %.1f s (render %.1f backward %.1f adjust %.1f adam %.1f)\n",
              summary.initial_elements, summary.final_elements, summary.grown_elements, summary.pruned_elements,
              summary.adjusts, summary.seconds, summary.render_seconds, summary.backward_seconds,
              summary.adjust_seconds, summary.adam_seconds);
  EXPECT_EQ(cloud.Validate(), "");
}

TEST(GaussianTrainer, SameSeedSameCloudOnAnyThreadCount) {
  GaussianCloud one = InitialGaussians(Case().points, {}, 3), two = one;
  GaussianTrainOptions o;
  o.iterations = 150;
  o.min_densification_interval = 10;
  o.max_gaussians = 10000;
  o.num_threads = 1;
  TrainGaussians(Case().train, o, &one);
  o.num_threads = 2;
  TrainGaussians(Case().train, o, &two);
  EXPECT_TRUE(SameBytes(one.means, two.means));
  EXPECT_TRUE(SameBytes(one.sh, two.sh));
  EXPECT_TRUE(SameBytes(one.opacity_logits, two.opacity_logits));
}

TEST(GaussianTrainer, RejectsBadInput) {
  EXPECT_THROW(InitialGaussians({}, {}, 3), std::invalid_argument);
  EXPECT_THROW(InitialGaussians(Case().points, {Eigen::Vector3f::Zero()}, 3), std::invalid_argument);
  GaussianCloud cloud = InitialGaussians(Case().points, {}, 3);
  GaussianTrainOptions o;
  o.sh_degree = 4;
  EXPECT_THROW(TrainGaussians(Case().train, o, &cloud), std::invalid_argument);
  EXPECT_THROW(TrainGaussians({}, GaussianTrainOptions{}, &cloud), std::invalid_argument);
}

TEST(ScaffoldTrainer, RejectsBadInput) {
  ScaffoldGsModel model = InitialModel();
  ScaffoldTrainOptions o = ShortRun(10);
  o.lambda_dssim = 2;
  EXPECT_THROW(TrainScaffold(Case().train, o, &model), std::invalid_argument);
  EXPECT_THROW(TrainScaffold({}, ShortRun(10), &model), std::invalid_argument);
  std::vector<TrainingPhoto> distorted = Case().train;
  distorted[2].camera.distortion.k1 = 0.1;
  try {
    TrainScaffold(distorted, ShortRun(10), &model);
    FAIL() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find(distorted[2].name), std::string::npos) << e.what();
  }
  std::vector<TrainingPhoto> wrong_size = Case().train;
  wrong_size[0].rgb = Image(10, 10, 3);
  EXPECT_THROW(TrainScaffold(wrong_size, ShortRun(10), &model), std::invalid_argument);
}

}  // namespace
}  // namespace ugs
