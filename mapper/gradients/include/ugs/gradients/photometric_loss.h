// The training loss of 3DGS and Scaffold-GS on a rendered image against a
// photo, with its gradient w.r.t. the render:
//   L = (1 - lambda) mean |I - I_gt| + lambda (1 - SSIM(I, I_gt))
// SSIM as the reference train.py computes it (scaffold-gs.md section 4): per
// channel, an 11 x 11 Gaussian window of sigma 1.5, zero padding (the window
// sums over the image only, its weights not renormalised at the border),
// C1 = 0.01^2, C2 = 0.03^2, the mean of the map over pixels and channels.
// The filter is separable and its own adjoint (symmetric taps, zero
// padding), so the backward pass is three more filterings per channel.
//
// Masks (optional, W H, 0 = ignore, 1 = use): L1 averages over the used
// pixels' channels; SSIM is computed on the masked images (both multiplied
// by the mask) and averaged over the used pixels.
//
// Deterministic: rows are filtered independently and sums are reduced in a
// fixed order, so results are identical for any thread count.
#pragma once

#include <memory>
#include <span>
#include <string>
#include <vector>

namespace ugs {

struct PhotometricLossOptions {
  double lambda_dssim = 0.2;

  // Empty when valid (lambda in [0, 1], finite); else a sentence naming the field.
  std::string Validate() const;
};

struct PhotometricLossValue {
  double l1 = 0;     // mean |I - I_gt|
  double ssim = 0;   // mean SSIM
  double total = 0;  // (1 - lambda) l1 + lambda (1 - ssim)
};

// Images are 3 W H floats, pixel-interleaved r g b (RenderResult::rgb).
class PhotometricLoss {
 public:
  PhotometricLoss();
  ~PhotometricLoss();
  PhotometricLoss(PhotometricLoss&&) noexcept;
  PhotometricLoss& operator=(PhotometricLoss&&) noexcept;

  // The loss, and when d_rendered is not null, dL / d rendered (resized to 3 W H).
  // Throws std::invalid_argument on a size mismatch or invalid options.
  PhotometricLossValue Evaluate(std::span<const float> rendered, std::span<const float> target,
                                std::span<const float> mask, int width, int height,
                                const PhotometricLossOptions& options, std::vector<float>* d_rendered);

 private:
  struct Workspace;
  std::unique_ptr<Workspace> workspace_;
};

// Mean SSIM of two 3 W H images with the same window (no mask), for evaluation.
double MeanSsimRgb(std::span<const float> a, std::span<const float> b, int width, int height);

}  // namespace ugs
