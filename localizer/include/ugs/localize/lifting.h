// Lifting 2D matches to 3D with the rendered depth (method-notes section 1,
// step 5): X = world_from_cam * (z K^-1 [u, v, 1]^T), with the renderer's
// pixel-centre convention (pixel (i, j) is centred at (i, j), the principal
// point as the camera states it; the released code's W/2 offset is not
// reproduced).
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "ugs/formats/camera.h"
#include "ugs/formats/pose.h"
#include "ugs/render/rasterizer.h"

namespace ugs {

enum class LiftingDepth {
  kExpected,  // sum(w z) / sum(w): GS-CPR's; blurs across depth edges
  kMedian,    // depth where transmittance crosses 0.5: a real surface's depth
};

// Parses "expected" / "median"; throws std::invalid_argument naming the value.
LiftingDepth ParseLiftingDepth(const std::string& name);
const char* LiftingDepthName(LiftingDepth depth);

struct LiftingOptions {
  LiftingDepth depth = LiftingDepth::kMedian;
  // Pixels whose accumulated alpha is below this are not lifted: their depth
  // is an average over mostly empty space ("flying pixels").
  double min_alpha = 0.5;
  // Render pixels closer than this to the image border are not lifted
  // (the released code's 3 px: features there see a cut-off neighbourhood).
  double border_margin = 3.0;
  // Depth is interpolated bilinearly only where the four neighbouring depths
  // agree to this relative tolerance; across an edge the nearest pixel's
  // depth is used, so a point never lands between two surfaces.
  double max_relative_depth_step = 0.02;
  // Pixels whose expected and median depths differ by more than this
  // fraction of the nearer one are not lifted: the two agree on one opaque
  // surface and part where the pixel blends several (floaters, a
  // silhouette, a half-transparent blur), whose depth no PnP should trust.
  // 0: no gate.
  double max_depth_disagreement = 0;
  std::string Validate() const;
};

// One render's depth, alpha and (optional) uncertainty, as the lifting step
// needs them; pointers into a RenderResult, index y * width + x.
struct RenderedGeometry {
  int width = 0;
  int height = 0;
  const float* depth = nullptr;
  // The other depth (median when depth is the expected one, and the
  // reverse), for LiftingOptions::max_depth_disagreement; may be null.
  const float* other_depth = nullptr;
  const float* alpha = nullptr;
  const float* uncertainty = nullptr;  // may be null (a map without uncertainty)

  static RenderedGeometry FromRender(const RenderResult& render, LiftingDepth depth,
                                     const std::vector<float>* uncertainty = nullptr);
};

struct LiftedPoint {
  Eigen::Vector3d point3D_in_world;
  double depth = 0;        // z in the render camera
  double uncertainty = 0;  // U at the render pixel (0 without a map)
};

// Lifts the render pixel (continuous coordinates) through camera (the render
// camera, without distortion) at cam_from_world. Returns false (and leaves
// *lifted alone) where the pixel is outside the margin, its alpha is too low,
// its two depths disagree (max_depth_disagreement), or it has no positive
// finite depth.
bool LiftPixel(const Eigen::Vector2d& render_pixel, const RenderedGeometry& geometry, const PinholeCamera& camera,
               const Rigid3d& cam_from_world, const LiftingOptions& options, LiftedPoint* lifted);

}  // namespace ugs
