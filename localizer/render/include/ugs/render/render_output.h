// Renders as files: PNG colour, EXR channels, the uncertainty colour map.
#pragma once

#include <array>
#include <cstddef>
#include <string>
#include <vector>

#include "ugs/formats/image.h"
#include "ugs/render/rasterizer.h"

namespace ugs {

enum class RenderFileKind {
  kPng,  // 8-bit RGB
  kExr,  // float channels, see RenderResultToExrChannels
};

// By extension, case-insensitive (.png, .exr). Throws std::invalid_argument
// naming the path otherwise.
RenderFileKind RenderFileKindFromPath(const std::string& path);

// The colour as a 3-channel image (values as rendered; WritePng clamps).
Image RenderResultToImage(const RenderResult& render);

// R, G, B, A (alpha), depth (expected), depth_median, n_contrib (as float),
// then extra_0 .. extra_{num_extra-1}. Depths are view depths z in the map's
// units; 0 where nothing was blended.
std::vector<ExrChannel> RenderResultToExrChannels(const RenderResult& render);

// PNG: RGB; EXR: every channel above, then `uncertainty` when given (W * H
// values of U, uncertainty_render.h). Throws like WritePng / WriteExr and
// RenderFileKindFromPath.
void WriteRenderResult(const std::string& path, const RenderResult& render,
                       const std::vector<float>* uncertainty = nullptr);

// False-colour image of U (turbo colour map): each value is normalised to
// [0, 1] between the 5th and 95th percentiles of the pixels with geometry
// (n_contrib > 0), as the UPnP normalises it; pixels without geometry are
// black.
Image UncertaintyColormap(const std::vector<float>& uncertainty, const RenderResult& render);

// Where --colormap writes: OUT.png -> OUT_uncertainty.png (beside it).
std::string ColormapPath(const std::string& output_path);

}  // namespace ugs
