// CPU forward rasterizer of 3D Gaussians with the INRIA 3DGS math
// (method-notes section 5): EWA projection, 16x16 tiles, per-tile depth order,
// front-to-back alpha blending with the 1/255, 0.99 and 1e-4 thresholds.
//
// Output is independent of tiling and thread count: a Gaussian touches a pixel
// only when the pixel centre lies inside its square footprint
// |u - mean_u| <= radius and |v - mean_v| <= radius (tiles only accelerate
// that test), and pixels are blended in the global (depth, index) order.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "ugs/formats/camera.h"
#include "ugs/formats/gaussians.h"
#include "ugs/formats/pose.h"

namespace ugs {

enum class FootprintExtent {
  kThreeSigma,    // INRIA: radius = ceil(3 sqrt(lambda_max))
  kOpacityAware,  // gsplat: ceil(min(3.33, sqrt(2 ln(255 o))) sqrt(lambda_max))
};

struct RenderOptions {
  // Gaussians with view depth z <= near_plane are culled (INRIA uses 0.2,
  // which removes whole walls indoors; 0.01 is the project default).
  double near_plane = 0.01;
  // Colour composited where transmittance remains: C += T * background.
  float background[3] = {0.f, 0.f, 0.f};
  // SH degree used (clamped to the map's); -1: the map's.
  int sh_degree = -1;
  FootprintExtent extent = FootprintExtent::kThreeSigma;
  // Added to the 2D covariance diagonal (INRIA's anti-aliasing dilation).
  float covariance_dilation = 0.3f;
  // 0: TBB's default; otherwise the number of threads used.
  int num_threads = 0;
  // Scaffold-GS maps with an appearance embedding: the row (a training
  // photo's) their colour MLP reads; -1: the mean of the rows. Ignored by
  // explicit clouds and by maps without an embedding.
  int appearance_index = -1;

  // Empty string when valid, else a sentence naming the field and value.
  std::string Validate() const;
  bool operator==(const RenderOptions&) const = default;
};

// Per-Gaussian scalars composited like colour: E_c = sum_i w_i e_{i,c},
// w_i = alpha_i T_i (no normalisation, no background).
struct ExtraChannels {
  int count = 0;
  const float* values = nullptr;  // N * count, values[i * count + c]
};

struct RenderResult {
  int width = 0;
  int height = 0;
  // Planar per-pixel buffers, index y * width + x.
  std::vector<float> rgb;           // 3 * W * H, interleaved r g b per pixel
  std::vector<float> alpha;         // 1 - T_final
  std::vector<float> depth;         // sum(w z) / sum(w); 0 where sum(w) == 0
  std::vector<float> depth_median;  // z of the Gaussian at which T first drops
                                    // to <= 0.5; 0 if it never does
  std::vector<uint32_t> n_contrib;  // Gaussians blended into the pixel
  int num_extra = 0;
  std::vector<float> extra;         // num_extra * W * H, pixel-interleaved
};

struct RenderSummary {
  std::size_t num_gaussians = 0;
  std::size_t num_visible = 0;              // projected, inside the image
  std::size_t num_tile_intersections = 0;   // (Gaussian, tile) pairs
  std::size_t num_evaluations = 0;          // (Gaussian, pixel) pairs whose alpha was computed
  // Working memory the Renderer holds after the frame (projection, sort and
  // tile lists), excluding the RenderResult buffers.
  std::size_t peak_scratch_bytes = 0;
  // preprocess: projection, SH colour, depth sort and tile binning.
  double preprocess_ms = 0, blend_ms = 0, total_ms = 0;
};

// Renders repeatedly with reusable working memory: page faults on fresh
// buffers cost more than the projection itself on small frames, so a caller
// that renders many frames (particles, training views) keeps one Renderer per
// thread. A Renderer is not thread-safe; distinct Renderers are independent.
class Renderer {
 public:
  Renderer();
  ~Renderer();
  Renderer(Renderer&&) noexcept;
  Renderer& operator=(Renderer&&) noexcept;

  // Renders cloud through a pinhole camera (its distortion is ignored: render
  // the undistorted camera) into *result, reusing its buffers. Throws
  // std::invalid_argument on invalid options, camera or extra channels.
  void Render(const GaussianCloud& cloud, const PinholeCamera& camera, const Rigid3d& cam_from_world,
              const RenderOptions& options, const ExtraChannels& extra, RenderResult* result,
              RenderSummary* summary = nullptr);

 private:
  struct Workspace;
  std::unique_ptr<Workspace> workspace_;
};

// One-off render with a temporary Renderer.
RenderResult Render(const GaussianCloud& cloud, const PinholeCamera& camera,
                    const Rigid3d& cam_from_world, const RenderOptions& options = {},
                    const ExtraChannels& extra = {}, RenderSummary* summary = nullptr);

}  // namespace ugs
