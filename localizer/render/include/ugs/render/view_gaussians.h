// The Gaussians a map shows one view: the one way the renderer's users
// (render command, localizer, bake, export) get them, whichever the model.
// An explicit cloud is taken as it is (no copy); a Scaffold-GS model is
// decoded for the view (ugs/render/scaffold_decoder.h), so every render
// shows the neural Gaussians of its own pose, as the reference renders them.
//
// Per-element values of the map (its baked uncertainty) follow through
// element_index: Gaussian i of cloud() is element element(i) of the model.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "ugs/formats/camera.h"
#include "ugs/formats/gaussians.h"
#include "ugs/formats/pose.h"
#include "ugs/formats/splat_model.h"
#include "ugs/render/rasterizer.h"
#include "ugs/render/scaffold_decoder.h"
#include "ugs/render/uncertainty_render.h"

namespace ugs {

// How Scaffold-GS models are decoded for a render with these options: the
// prefilter takes the renderer's near plane (Scaffold-GS uses 0.2 for both),
// the colour MLP the renderer's appearance row (the mean by default), the
// renderer's threads.
ScaffoldDecodeOptions DecodeOptionsFor(const RenderOptions& render);

class ViewGaussians {
 public:
  // Takes model's Gaussians for the view. model must outlive the next Update
  // (an explicit cloud is referenced, not copied). Throws
  // std::invalid_argument like ScaffoldDecoder::Decode.
  void Update(const SplatModel& model, const PinholeCamera& camera, const Rigid3d& cam_from_world,
              const ScaffoldDecodeOptions& options);

  const GaussianCloud& cloud() const { return *cloud_; }
  // True when cloud() was decoded (a Scaffold-GS model).
  bool decoded() const { return cloud_ == &decoded_; }
  // The model element of Gaussian i: i for an explicit cloud, a * k + j for
  // Scaffold-GS.
  std::size_t element(std::size_t i) const { return decoded() ? element_index_[i] : i; }
  // Empty for an explicit cloud (the identity).
  std::span<const uint32_t> element_index() const {
    return decoded() ? std::span<const uint32_t>(element_index_) : std::span<const uint32_t>();
  }
  const ScaffoldDecodeSummary& decode_summary() const { return summary_; }

  // per_element (NumElements(model) values) gathered for cloud()'s Gaussians.
  void Gather(const std::vector<float>& per_element, std::vector<float>* per_gaussian) const;

 private:
  const GaussianCloud* cloud_ = &decoded_;
  GaussianCloud decoded_;
  std::vector<uint32_t> element_index_;
  ScaffoldDecoder decoder_;
  ScaffoldDecodeSummary summary_;
};

// Renders a map (either model) with reusable working memory for both the
// decoding and the rasterizer: one per thread, as Renderer.
class MapRenderer {
 public:
  // Renders model from the view into *result. summary, if given, receives the
  // rasterizer's figures; the decoding's are in view().decode_summary().
  void Render(const SplatModel& model, const PinholeCamera& camera, const Rigid3d& cam_from_world,
              const RenderOptions& options, RenderResult* result, RenderSummary* summary = nullptr);

  // Colour, depth and U in one pass (ugs/render/uncertainty_render.h), from
  // the model's per-element uncertainty (NumElements(model) finite values).
  void RenderWithUncertainty(const SplatModel& model, const std::vector<float>& per_element_uncertainty,
                             const PinholeCamera& camera, const Rigid3d& cam_from_world, const RenderOptions& options,
                             UncertaintyComposite composite, RenderResult* result, std::vector<float>* uncertainty,
                             RenderSummary* summary = nullptr);

  // The Gaussians of the last render.
  const ViewGaussians& view() const { return view_; }
  ViewGaussians& view() { return view_; }
  Renderer& renderer() { return renderer_; }

 private:
  ViewGaussians view_;
  Renderer renderer_;
  std::vector<float> gathered_;
};

}  // namespace ugs
