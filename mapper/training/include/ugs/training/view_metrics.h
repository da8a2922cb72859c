// Image quality of a trained map at posed photos: PSNR (of the render clamped
// to [0, 1]) and SSIM (the training loss's window, photometric_loss.h), as the
// reference's metrics compute them; masked photos are scored over their mask.
#pragma once

#include <string>
#include <vector>

#include "ugs/formats/splat_model.h"
#include "ugs/training/training_photos.h"

namespace ugs {

struct ViewMetric {
  std::string name;
  double psnr = 0, ssim = 0;
};

struct ViewMetrics {
  std::vector<ViewMetric> views;
  double mean_psnr = 0, mean_ssim = 0;
  double seconds = 0;
};

// Renders the model at each photo (Scaffold-GS: the prefilter and renderer's
// near plane near_plane, the mean appearance row) and scores it.
ViewMetrics EvaluateViews(const SplatModel& model, const std::vector<TrainingPhoto>& photos, double near_plane);

}  // namespace ugs
