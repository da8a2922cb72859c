// Backward pass of the CPU rasterizer (rasterizer.h), with the INRIA 3DGS
// math (backward.cu): per pixel, back to front from the final transmittance,
// gradients with respect to each Gaussian's 2D mean, conic, opacity, colour
// and depth; then, per Gaussian, through the EWA projection, the 3D
// covariance, the SH evaluation, the sigmoid and the quaternion normalisation
// (projection_jacobian.h) to the raw stored parameters and the camera pose.
//
// The forward's discrete decisions are replayed exactly, with the same float
// arithmetic (splat_math.h, ProjectGaussian): footprint square, power > 0
// skip, 1/255 skip, 1e-4 stop, and the 0.99 cap, whose capped alphas are
// constant (no gradient to power or opacity). Results are identical bytes for
// any number of threads: each tile writes partial sums to its own slots, and
// slots are reduced per Gaussian in a fixed order.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <memory>
#include <span>
#include <vector>

#include "ugs/formats/camera.h"
#include "ugs/formats/gaussians.h"
#include "ugs/formats/pose.h"
#include "ugs/gradients/projection_jacobian.h"
#include "ugs/render/rasterizer.h"

namespace ugs {

// Gradients of a scalar loss L with respect to Render's output buffers, in
// RenderResult's layouts; an empty span means zero.
struct RenderOutputGradients {
  std::span<const float> rgb;    // 3 W H: dL / d rgb
  std::span<const float> alpha;  // W H: dL / d alpha (1 - T_final)
  std::span<const float> depth;  // W H: dL / d depth, the expected depth sum(w z) / sum(w)
};

// dL / d the raw stored parameters, laid out as the GaussianCloud arrays.
struct GaussianGradients {
  std::vector<float> means;           // 3N
  std::vector<float> log_scales;      // 3N
  std::vector<float> rotations;       // 4N, w.r.t. the unnormalised quaternion
  std::vector<float> opacity_logits;  // N
  std::vector<float> sh;              // N K 3, every coefficient (0 beyond the degree used)
};

struct RenderBackwardResult {
  GaussianGradients gaussians;
  // dL / d the projected 2D mean (u, v) in pixels, 2N, for densification
  // statistics (INRIA's viewspace-point gradient is this times (W/2, H/2),
  // its NDC units); 0 for Gaussians not rendered.
  std::vector<float> means2d;
  // 1 for Gaussians that were projected into the image and blended on some
  // tile (INRIA's radii > 0), else 0; N values.
  std::vector<uint8_t> rendered;
  // dL / d delta for cam_from_world <- Exp(delta) * cam_from_world,
  // delta = (omega, v) in the camera frame (projection_jacobian.h).
  Eigen::Matrix<double, kPoseDimension, 1> cam_from_world = Eigen::Matrix<double, kPoseDimension, 1>::Zero();
};

// Which rendered channels the per-view information sums over.
struct InformationChannels {
  bool rgb = true;     // the three colour channels (background as in the options)
  bool depth = false;  // the expected depth
};

// Packed upper triangle of a symmetric kNumViewQuantities^2 matrix, row-major.
inline constexpr int kNumPackedInformation = kNumViewQuantities * (kNumViewQuantities + 1) / 2;
inline constexpr int PackedInformationIndex(int row, int col) {
  const int i = row < col ? row : col, j = row < col ? col : row;
  return i * kNumViewQuantities - i * (i - 1) / 2 + (j - i);
}

// The second-order counterpart of the backward pass, for the Fisher
// information: for every Gaussian blended into at least one pixel,
// M = sum over pixels p and chosen channels c of g g^T, where
// g = d out_{p,c} / d q is the gradient of the pixel's channel value with
// respect to the Gaussian's per-view quantities q (ViewQuantity). With G the
// Gaussian's ViewJacobian, diag(G^T M G) is exactly sum_{p,c} (G^T g)^2.
//
// visit(index, packed) receives each such Gaussian's cloud index and its M
// (kNumPackedInformation values, PackedInformationIndex), once per Gaussian,
// concurrently from several threads in no fixed order: it must only touch
// state of its own Gaussian. M itself does not depend on the thread count.
using InformationVisitor = std::function<void(std::size_t index, const double* packed)>;

// Backward passes with reusable working memory (as Renderer: fresh buffers
// page-fault anew for every view), for callers that differentiate many views.
// Not thread-safe; distinct BackwardRenderers are independent.
class BackwardRenderer {
 public:
  BackwardRenderer();
  ~BackwardRenderer();
  BackwardRenderer(BackwardRenderer&&) noexcept;
  BackwardRenderer& operator=(BackwardRenderer&&) noexcept;

  // Gradients of L through Render(cloud, camera, cam_from_world, options),
  // into *result (its buffers reused). Throws std::invalid_argument like
  // Render, or when a non-empty gradient buffer has the wrong size.
  void Backward(const GaussianCloud& cloud, const PinholeCamera& camera, const Rigid3d& cam_from_world,
                const RenderOptions& options, const RenderOutputGradients& output_gradients,
                RenderBackwardResult* result);

  // The forward and backward of one training step without a second
  // projection and replay: RenderForBackward renders rgb (3 W H, as Render
  // composites it, by the backward's replay of the blending: the same
  // decisions, colour sums within float rounding of Render's) and keeps the
  // view; BackwardOfLastRender then gives exactly what Backward would for
  // that render. cloud must stay alive and unchanged in between; each render
  // serves one backward. Throws like Render and Backward, and when
  // BackwardOfLastRender has no render to go with.
  void RenderForBackward(const GaussianCloud& cloud, const PinholeCamera& camera, const Rigid3d& cam_from_world,
                         const RenderOptions& options, std::vector<float>* rgb);
  void BackwardOfLastRender(const RenderOutputGradients& output_gradients, RenderBackwardResult* result);

  // The per-view information of every blended Gaussian, to visit (above).
  // Throws like Render; the options' background enters the colour channels.
  void VisitInformation(const GaussianCloud& cloud, const PinholeCamera& camera, const Rigid3d& cam_from_world,
                        const RenderOptions& options, const InformationChannels& channels,
                        const InformationVisitor& visit);

 private:
  struct Workspace;
  std::unique_ptr<Workspace> workspace_;
};

// One-off passes with a temporary BackwardRenderer.
RenderBackwardResult RenderBackward(const GaussianCloud& cloud, const PinholeCamera& camera,
                                    const Rigid3d& cam_from_world, const RenderOptions& options,
                                    const RenderOutputGradients& output_gradients);
void VisitViewInformation(const GaussianCloud& cloud, const PinholeCamera& camera, const Rigid3d& cam_from_world,
                          const RenderOptions& options, const InformationChannels& channels,
                          const InformationVisitor& visit);

}  // namespace ugs
