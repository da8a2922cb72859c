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
  ScaffoldTrainSummary summary;
  TrainScaffold(Case().train, ShortRun(400), &model, &summary);
  const double after = EvaluateViews(SplatModel(model), Case().test, 0.2).mean_psnr;
  EXPECT_EQ(summary.iterations, 400);
  EXPECT_LT(summary.last_loss, 0.6 * summary.first_loss);
  EXPECT_GT(after, before + 4.0) << "held-out PSNR " << before << " -> " << after;
  EXPECT_GT(summary.adjusts, 0u);
  EXPECT_EQ(summary.final_anchors, model.anchors.size() / 3);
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

TEST(ScaffoldTrainer, TimeBudgetEndsTheRun) {
  ScaffoldGsModel model = InitialModel();
  ScaffoldTrainOptions o = ShortRun(1000000);
  o.time_budget_seconds = 1.5;
  ScaffoldTrainSummary summary;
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
  callbacks.snapshot = [&](const ScaffoldGsModel& m, const TrainProgress&) { snapshots += m.Validate().empty(); };
  callbacks.snapshot_every_seconds = 1e9;  // only the final one
  TrainScaffold(Case().train, ShortRun(30), &model, nullptr, callbacks);
  EXPECT_EQ(snapshots, 1);
  ASSERT_GE(seen.size(), 3u);
  EXPECT_EQ(seen[0].iteration, 10);
  EXPECT_EQ(seen.back().iteration, 30);
  EXPECT_DOUBLE_EQ(seen.back().progress, 1.0);
  EXPECT_GT(seen.back().psnr, 0.0);
  EXPECT_GT(seen.back().num_anchors, 0u);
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
