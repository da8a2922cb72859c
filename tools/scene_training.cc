#include "scene_training.h"

#include <algorithm>
#include <chrono>
#include <cstdio>

#include "ugs/mapper/counter_random.h"
#include "ugs/render/rasterizer.h"
#include "ugs/training/scaffold_init.h"
#include "ugs/training/scaffold_trainer.h"
#include "ugs/training/view_metrics.h"
#include "ugs/triangulation/triangulation.h"

namespace ugs::bench {

std::vector<TrainingPhoto> SceneRenders(const SynthScene& scene, const SynthSceneOptions& scene_options,
                                        const std::vector<PosedImage>& views) {
  std::vector<TrainingPhoto> photos;
  Renderer renderer;
  RenderResult result;
  for (const PosedImage& view : views) {
    renderer.Render(scene.clean, view.camera, view.cam_from_world, SynthRenderOptions(scene_options), {}, &result);
    TrainingPhoto photo;
    photo.name = view.name;
    photo.camera = view.camera;
    photo.cam_from_world = view.cam_from_world;
    photo.rgb = Image(view.camera.width, view.camera.height, 3);
    for (std::size_t e = 0; e < result.rgb.size(); ++e) photo.rgb.data[e] = std::clamp(result.rgb[e], 0.0f, 1.0f);
    photos.push_back(std::move(photo));
  }
  return photos;
}

ScaffoldGsModel TrainOnSceneRenders(const SynthScene& scene, const SynthSceneOptions& scene_options,
                                    const std::vector<PosedImage>& training_views,
                                    const SceneTrainingOptions& options, SceneTrainingReport* report) {
  const auto start = std::chrono::steady_clock::now();
  const std::vector<TrainingPhoto> photos = SceneRenders(scene, scene_options, training_views);
  std::vector<TriangulationView> triangulation_views;
  for (const TrainingPhoto& p : photos) triangulation_views.push_back({&p.rgb, nullptr, p.camera, p.cam_from_world});
  TriangulationOptions triangulation;
  triangulation.num_threads = options.num_threads;
  TriangulatedPoints points = TriangulatePoints(triangulation_views, triangulation);
  report->triangulated_points = points.points_in_world.size();
  const CounterRandom random = CounterRandom(options.random_points_seed).Key({0x726e64});
  for (int i = 0; i < options.random_points; ++i) {
    const Eigen::Vector3d u(random.Uniform(3 * i), random.Uniform(3 * i + 1), random.Uniform(3 * i + 2));
    points.points_in_world.push_back(scene.room.min + u.cwiseProduct(scene.room.max - scene.room.min));
  }
  ScaffoldInitOptions init;
  init.config.voxel_size = 0;
  ScaffoldInitSummary init_summary;
  ScaffoldGsModel model =
      InitialScaffoldModel(points.points_in_world, init, static_cast<int>(photos.size()), &init_summary);
  report->initial_anchors = init_summary.num_anchors;
  report->voxel_size = init_summary.voxel_size;
  ScaffoldTrainOptions train;
  train.iterations = options.iterations;
  train.num_threads = options.num_threads;
  train.seed = options.train_seed;
  TrainSummary summary;
  TrainScaffold(photos, train, &model, &summary);
  report->iterations = summary.iterations;
  report->final_anchors = summary.final_elements;
  const ViewMetrics held_out =
      EvaluateViews(model, SceneRenders(scene, scene_options, scene.query_views.images), train.near_plane);
  report->query_psnr = held_out.mean_psnr;
  report->query_ssim = held_out.mean_ssim;
  report->seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return model;
}

void PrintSceneTrainingReport(const SceneTrainingReport& report) {
  std::printf("train: %zu triangulated points -> %zu anchors (voxel %.3f m), %d iterations -> %zu anchors, %.1f s; "
              "query photos: %.1f dB, SSIM %.3f\n",
              report.triangulated_points, report.initial_anchors, report.voxel_size, report.iterations,
              report.final_anchors, report.seconds, report.query_psnr, report.query_ssim);
}

}  // namespace ugs::bench
