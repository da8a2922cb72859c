// What every trainer (Scaffold-GS, 3DGS) reports while and after it runs,
// and the callbacks it takes.
#pragma once

#include <cstddef>
#include <functional>
#include <vector>

#include "ugs/formats/splat_model.h"
#include "ugs/training/train_state.h"

namespace ugs {

// One line of progress, given to the callback every `progress_every`
// iterations and at the end.
struct TrainProgress {
  int iteration = 0;        // done
  int iterations = 0;       // planned (with a time budget: the estimate)
  double progress = 0;      // p in [0, 1]
  double loss = 0, psnr = 0;  // of the last iteration's photo, smoothed
  std::size_t num_elements = 0;  // anchors (Scaffold-GS) or Gaussians (3DGS)
  std::size_t num_kept = 0;      // Gaussians rendered at the last photo
  double seconds = 0, iterations_per_second = 0, eta_seconds = 0;
};

struct TrainSummary {
  int iterations = 0;
  std::size_t initial_elements = 0, final_elements = 0, grown_elements = 0, pruned_elements = 0, adjusts = 0;
  std::size_t capped_densifications = 0;  // 3DGS: steps that hit max_gaussians
  double extent = 0;
  double first_loss = 0, last_loss = 0;  // mean over the first / last 5 % of the iterations
  double seconds = 0, decode_seconds = 0, render_seconds = 0, loss_seconds = 0, backward_seconds = 0,
         adam_seconds = 0, adjust_seconds = 0;
  double rasterizer_backward_seconds = 0;  // of backward_seconds
  std::vector<float> loss_curve;  // per iteration
};

using TrainProgressCallback = std::function<void(const TrainProgress&)>;
using TrainSnapshotCallback = std::function<void(const SplatModel&, const TrainProgress&)>;

struct TrainCallbacks {
  TrainProgressCallback progress;  // every progress_every iterations and at the end
  int progress_every = 10;
  // The model as it stands, every snapshot_every_seconds of training (e.g.
  // to score held-out views against wall time). The time spent in it does
  // not count towards the time budget, so a snapshot leaves the run as it
  // would be without it.
  TrainSnapshotCallback snapshot;
  double snapshot_every_seconds = 60;
  // The model and the run's state every checkpoint_every iterations (0:
  // never), to resume from (TrainScaffold's and TrainGaussians' resume_from).
  std::function<void(const SplatModel&, const TrainState&)> checkpoint;
  int checkpoint_every = 0;
};

}  // namespace ugs
