// The slow, obvious renderer the fast rasterizer is tested against: per
// pixel, every visible Gaussian in global depth order, no tiles, no SIMD, no
// threads. It shares only the per-Gaussian projection and the blending
// arithmetic (splat_math.h), which have their own closed-form tests.
#pragma once

#include "ugs/render/rasterizer.h"

namespace ugs::testing {

RenderResult ReferenceRender(const GaussianCloud& cloud, const PinholeCamera& camera,
                             const Rigid3d& cam_from_world, const RenderOptions& options = {},
                             const ExtraChannels& extra = {});

}  // namespace ugs::testing
