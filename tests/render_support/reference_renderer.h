// The slow, obvious renderer the fast rasterizer is tested against: per
// pixel, every visible Gaussian in global depth order, no tiles, no SIMD, no
// threads. It shares no code with the production renderer: the projection
// (EWA with the pinhole Jacobian), the colour (real SH from the textbook
// definition, real_sh.h) and the blending are written here from the formulas
// of docs/renderer.md, in double, with the production conventions (the
// clamped Jacobian, the 0.3 dilation, INRIA's lambda_max floor, the 3-sigma /
// opacity-aware extent, the 0.99 cap, the 1/255 skip, the 1e-4 stop, the near
// plane, (depth, index) order).
//
// Being double, it cannot take the float renderer's discrete decisions bit
// for bit: a pixel where any decision (near plane, footprint edge, radius,
// 1/255 skip, transmittance stop, median, depth order) lies within the float
// renderer's rounding of its threshold is marked ambiguous; the comparison
// holds on every other pixel, and the ambiguous ones must stay rare.
#pragma once

#include <cstdint>
#include <vector>

#include "ugs/render/rasterizer.h"

namespace ugs::testing {

struct ReferenceImage {
  RenderResult result;
  std::vector<uint8_t> ambiguous;  // per pixel, 1 where a decision is too close to call
  std::size_t num_ambiguous = 0;
};

ReferenceImage ReferenceRenderWithMargins(const GaussianCloud& cloud, const PinholeCamera& camera,
                                          const Rigid3d& cam_from_world, const RenderOptions& options = {},
                                          const ExtraChannels& extra = {});

RenderResult ReferenceRender(const GaussianCloud& cloud, const PinholeCamera& camera,
                             const Rigid3d& cam_from_world, const RenderOptions& options = {},
                             const ExtraChannels& extra = {});

}  // namespace ugs::testing
