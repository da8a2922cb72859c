#include "ugs/training/view_metrics.h"

#include <algorithm>
#include <chrono>
#include <cmath>

#include "ugs/gradients/photometric_loss.h"
#include "ugs/render/view_gaussians.h"

namespace ugs {
namespace {

double Psnr(const std::vector<float>& rendered, const Image& photo, const std::vector<float>& mask) {
  double sum = 0, used = 0;
  const std::size_t n = rendered.size() / 3;
  for (std::size_t p = 0; p < n; ++p) {
    const double w = mask.empty() ? 1.0 : mask[p];
    if (w == 0) continue;
    for (int c = 0; c < 3; ++c) {
      const double d = std::clamp(double(rendered[3 * p + c]), 0.0, 1.0) - photo.data[3 * p + c];
      sum += w * d * d;
    }
    used += 3 * w;
  }
  const double mse = used > 0 ? sum / used : 0;
  return mse > 0 ? -10.0 * std::log10(mse) : 100.0;
}

}  // namespace

ViewMetrics EvaluateViews(const SplatModel& model, const std::vector<TrainingPhoto>& photos, double near_plane) {
  const auto start = std::chrono::steady_clock::now();
  ViewMetrics metrics;
  RenderOptions render;
  render.near_plane = near_plane;
  MapRenderer renderer;
  RenderResult result;
  PhotometricLoss ssim;
  PhotometricLossOptions ssim_only;
  ssim_only.lambda_dssim = 1.0;
  std::vector<float> clamped;
  for (const TrainingPhoto& photo : photos) {
    renderer.Render(model, photo.camera, photo.cam_from_world, render, &result);
    clamped.resize(result.rgb.size());
    for (std::size_t e = 0; e < clamped.size(); ++e) clamped[e] = std::clamp(result.rgb[e], 0.0f, 1.0f);
    ViewMetric m;
    m.name = photo.name;
    m.psnr = Psnr(result.rgb, photo.rgb, photo.mask);
    m.ssim = ssim.Evaluate(clamped, photo.rgb.data, photo.mask, photo.camera.width, photo.camera.height, ssim_only,
                           nullptr)
                 .ssim;
    metrics.views.push_back(m);
    metrics.mean_psnr += m.psnr;
    metrics.mean_ssim += m.ssim;
  }
  if (!photos.empty()) metrics.mean_psnr /= photos.size(), metrics.mean_ssim /= photos.size();
  metrics.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return metrics;
}

}  // namespace ugs
