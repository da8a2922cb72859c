// The per-pixel geometric uncertainty map U, composited from a per-Gaussian
// baked value v_i (docs/uncertainty.md) by the renderer's extra channel.
//
// Both compositing rules of method-notes section 2 are offered:
// - kPaperEq7 (paper Eq. 7): U = (1/N) sum_i v_i d_i alpha_i T_i, with d_i the
//   Gaussian's view depth and N the number of Gaussians blended at the pixel.
// - kReleasedCode (the released UGS-Loc code): E = sum_i v_i max(d_i, 0) w_i,
//   then U = log((E - min_image E + 1e-6) / N).
// Pixels where nothing is blended (N = 0) get U = 0 in both: they have no
// depth, so the lifting step never uses them.
#pragma once

#include <vector>

#include "ugs/render/rasterizer.h"

namespace ugs {

enum class UncertaintyComposite { kPaperEq7, kReleasedCode };

// Parses "paper" / "released"; throws std::invalid_argument naming the value.
UncertaintyComposite ParseUncertaintyComposite(const std::string& name);
const char* UncertaintyCompositeName(UncertaintyComposite composite);

// v_i * max(z_i, 0), z_i the view depth of Gaussian i: the extra channel
// whose composite sum_i w_i v_i z_i both rules start from.
std::vector<float> DepthWeightedValues(const GaussianCloud& cloud, const std::vector<float>& per_gaussian,
                                       const Rigid3d& cam_from_world);

// U from a render whose extra channel `channel` holds the composite of
// DepthWeightedValues. Returns W * H values.
std::vector<float> CompositeUncertainty(const RenderResult& render, int channel, UncertaintyComposite composite);

// Renders colour, depth and U in one pass: result->extra gains one channel
// (the depth-weighted composite), *uncertainty receives U. per_gaussian must
// hold one finite value per Gaussian (std::invalid_argument otherwise).
void RenderWithUncertainty(Renderer& renderer, const GaussianCloud& cloud, const std::vector<float>& per_gaussian,
                           const PinholeCamera& camera, const Rigid3d& cam_from_world, const RenderOptions& options,
                           UncertaintyComposite composite, RenderResult* result, std::vector<float>* uncertainty,
                           RenderSummary* summary = nullptr);

}  // namespace ugs
