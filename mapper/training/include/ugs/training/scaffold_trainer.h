// Scaffold-GS training from posed photos, following the reference train.py
// (scaffold-gs.md sections 4-5): per iteration one training photo (the
// reference's stack order rule), its anchors decoded, rendered, the loss
// 0.8 L1 + 0.2 D-SSIM + 0.01 mean scale volume, the backward pass through the
// rasterizer, the decoder and the MLPs, the anchor statistics, anchor growing
// on the three-level voxel rule and pruning on its schedule, and one dense
// Adam step over the reference's parameter groups and learning-rate
// schedules.
//
// The schedule (learning-rate decay, statistics window, growing window and
// interval) is the reference's 30000-iteration one expressed in progress
// p in [0, 1]: p = iteration / iterations, or, with a time budget, the
// fraction of the budget spent (which compresses the schedule to the
// budget; results then depend on the machine's speed). Divergences from the
// reference are listed in docs/training.md.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "ugs/formats/scaffold_gs.h"
#include "ugs/training/training_photos.h"
#include "ugs/training/training_run.h"

namespace ugs {

struct ScaffoldTrainOptions {
  int iterations = 30000;
  // > 0: train until this many seconds have passed (p = elapsed / budget);
  // iterations is then only an upper bound.
  double time_budget_seconds = 0;

  // Learning rates (the reference's defaults). The offsets' rates are
  // multiplied by the scene extent (1.1 x the largest distance of a training
  // camera centre from their mean), as the reference's spatial_lr_scale.
  double offset_lr = 0.01, offset_lr_final = 0.0001;
  double feature_lr = 0.0075;
  double scaling_lr = 0.007;
  double mlp_opacity_lr = 0.002, mlp_opacity_lr_final = 0.00002;
  double mlp_cov_lr = 0.004, mlp_cov_lr_final = 0.004;
  double mlp_color_lr = 0.008, mlp_color_lr_final = 0.00005;
  double mlp_featurebank_lr = 0.01, mlp_featurebank_lr_final = 0.00001;
  double appearance_lr = 0.05, appearance_lr_final = 0.0005;

  double lambda_dssim = 0.2;
  double scale_regularisation = 0.01;  // hard-coded in the reference

  // Densification, in the reference's iterations of a 30000-iteration run
  // (scaled by progress): statistics from 500, adjust every interval from
  // 1500 until 15000.
  double start_stat = 500, update_from = 1500, update_until = 15000;
  // Iterations between adjusts; 0: 100 scaled to the run's length, at least
  // min_update_interval (the ready and prune thresholds follow it, as the
  // reference derives them from its interval).
  int update_interval = 0;
  int min_update_interval = 20;
  double success_threshold = 0.8;
  double densify_grad_threshold = 0.0002;
  double min_opacity = 0.005;
  int update_depth = 3, update_init_factor = 16, update_hierarchy_factor = 4;
  double max_log_scale = 0.05;  // the clamp of scaling[3:6] at every adjust

  // CPU-friendly, changes results (not in the reference): for progress
  // p < coarse_until, train on the photos downscaled by coarse_factor (area
  // filter), 1/coarse_factor^2 of the pixels per iteration. 0: off.
  double coarse_until = 0;
  int coarse_factor = 2;

  double near_plane = 0.2;  // the reference rasterizer's (and prefilter's)
  std::uint64_t seed = 0;
  int num_threads = 0;  // 0: TBB's default

  std::string Validate() const;
};

// Trains model (a model from InitialScaffoldModel) on the photos; appearance
// rows (when appearance_dim > 0) index the photos. Throws
// std::invalid_argument on invalid options or photos. Deterministic for a
// given seed, iteration count and thread count (and the same for any thread
// count: tested), unless a time budget sets the length.
// resume_from: a state a checkpoint of a run with the same options, photos
// and model wrote (callbacks.checkpoint); the run continues where it
// stopped, and gives the same model as the uninterrupted run (for an
// iteration-count schedule; tested).
void TrainScaffold(const std::vector<TrainingPhoto>& photos, const ScaffoldTrainOptions& options,
                   ScaffoldGsModel* model, TrainSummary* summary = nullptr,
                   const TrainCallbacks& callbacks = {}, const TrainState* resume_from = nullptr);

// The reference's scene extent of the photos' camera centres.
double CameraExtent(const std::vector<TrainingPhoto>& photos);

}  // namespace ugs
