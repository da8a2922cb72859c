// 3DGS training from posed photos, the INRIA recipe (Kerbl et al. 2023,
// train.py and gaussian_model.py): per iteration one photo (the stack rule),
// the loss 0.8 L1 + 0.2 D-SSIM, the rasterizer's backward pass, progressive
// SH (one band per 1000 iterations), densification from the view-space
// gradient (clone small Gaussians, split large ones in two), opacity resets,
// pruning of transparent and oversized Gaussians, and one Adam over the
// reference's parameter groups and rates. The schedule is the reference's
// 30000-iteration one in progress units, as for Scaffold-GS
// (scaffold_trainer.h); divergences are listed in docs/training.md.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "ugs/formats/gaussians.h"
#include "ugs/training/training_photos.h"
#include "ugs/training/training_run.h"

namespace ugs {

struct GaussianTrainOptions {
  int iterations = 30000;
  double time_budget_seconds = 0;  // > 0: progress is the budget spent

  // INRIA's rates; the means' are multiplied by the scene extent.
  double position_lr = 0.00016, position_lr_final = 0.0000016;
  double feature_lr = 0.0025;  // SH DC; the other bands get feature_lr / 20
  double opacity_lr = 0.05;
  double scaling_lr = 0.005;
  double rotation_lr = 0.001;
  double lambda_dssim = 0.2;

  int sh_degree = 3;
  double sh_increase_interval = 1000;  // reference iterations per band
  // Densification, in reference iterations (scaled by progress).
  double densify_from = 500, densify_until = 15000, densification_interval = 100;
  double opacity_reset_interval = 3000;
  int min_densification_interval = 20;  // iterations, for short runs
  double densify_grad_threshold = 0.0002;
  double percent_dense = 0.01;
  double min_opacity = 0.005;
  double max_world_size = 0.1;  // x extent: pruned after the first opacity reset
  // Not in the reference: densification adds at most up to this many
  // Gaussians, the largest gradients first. A short run densifies while the
  // loss is still high, where the reference's rule doubles the cloud at every
  // step; 0: no cap.
  std::size_t max_gaussians = 400000;

  double coarse_until = 0;  // as ScaffoldTrainOptions::coarse_until
  int coarse_factor = 2;
  double near_plane = 0.2;
  std::uint64_t seed = 0;
  int num_threads = 0;

  std::string Validate() const;
};

// The INRIA initialisation from points (SfM or triangulated): colours as
// SH DC (grey where none are given), scales log(sqrt(mean squared distance to
// the 3 nearest points)), identity rotations, opacity 0.1, SH of
// sh_degree. Throws std::invalid_argument for no points or a non-finite one.
GaussianCloud InitialGaussians(const std::vector<Eigen::Vector3d>& points_in_world,
                               const std::vector<Eigen::Vector3f>& rgb, int sh_degree);

// Trains cloud (from InitialGaussians) on the photos. Throws
// std::invalid_argument on invalid options, photos or cloud. Deterministic for
// a given seed, iteration count and thread count.
// resume_from: as TrainScaffold's.
void TrainGaussians(const std::vector<TrainingPhoto>& photos, const GaussianTrainOptions& options,
                    GaussianCloud* cloud, TrainSummary* summary = nullptr, const TrainCallbacks& callbacks = {},
                    const TrainState* resume_from = nullptr);

}  // namespace ugs
