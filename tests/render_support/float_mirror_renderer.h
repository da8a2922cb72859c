// The production renderer's own float arithmetic (ProjectGaussian,
// EvaluateShColour, splat_math.h) per pixel over each Gaussian's whole
// 3-sigma square, without tiles and without the alpha box the fast path
// clips to. Not an independent reference (reference_renderer.h is): it exists
// to show that the fast path's clipping drops no contribution its own float
// evaluation would make, which only the same float arithmetic can decide.
#pragma once

#include "ugs/render/rasterizer.h"

namespace ugs::testing {

RenderResult FloatMirrorRender(const GaussianCloud& cloud, const PinholeCamera& camera,
                               const Rigid3d& cam_from_world, const RenderOptions& options = {},
                               const ExtraChannels& extra = {});

}  // namespace ugs::testing
