// A Scaffold-GS map trained as `ugs-map train` trains one, from photos of the
// built-in scene (renders of its clean map): initial points triangulated from
// the photos (plus, optionally, points uniform in the room), anchors, the
// training loop. Shared by the benches that measure trained maps
// (ugs-bench-localize --model trained, ugs-uncertainty-evidence --model
// trained); never in a production library.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "ugs/formats/camera_set.h"
#include "ugs/formats/scaffold_gs.h"
#include "ugs/mapper/synth_scene.h"
#include "ugs/training/training_photos.h"

namespace ugs::bench {

struct SceneTrainingOptions {
  int iterations = 3000;
  // Points uniform in the scene's room added to the triangulated ones (as
  // `ugs-map train --init random` draws them in the cameras' ball): regions
  // too few photos see to triangulate then still get anchors, which training
  // can only constrain as well as those photos do.
  int random_points = 0;
  std::uint64_t random_points_seed = 1;
  std::uint64_t train_seed = 0;  // ScaffoldTrainOptions::seed
  int num_threads = 0;  // 0: all cores
};

struct SceneTrainingReport {
  std::size_t triangulated_points = 0;
  std::size_t initial_anchors = 0;
  double voxel_size = 0;
  int iterations = 0;
  std::size_t final_anchors = 0;
  double seconds = 0;
  // Held-out figures: the scene's query views (renders of the clean map).
  double query_psnr = 0, query_ssim = 0;
};

// The clean map rendered at the views, clamped to [0, 1]: the photos.
std::vector<TrainingPhoto> SceneRenders(const SynthScene& scene, const SynthSceneOptions& scene_options,
                                        const std::vector<PosedImage>& views);

// Trains on the renders at `training_views` and scores the query views.
ScaffoldGsModel TrainOnSceneRenders(const SynthScene& scene, const SynthSceneOptions& scene_options,
                                    const std::vector<PosedImage>& training_views,
                                    const SceneTrainingOptions& options, SceneTrainingReport* report);

// One line: points, anchors, iterations, time, query PSNR / SSIM.
void PrintSceneTrainingReport(const SceneTrainingReport& report);

}  // namespace ugs::bench
