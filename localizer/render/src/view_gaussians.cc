#include "ugs/render/view_gaussians.h"

#include <stdexcept>

namespace ugs {

ScaffoldDecodeOptions DecodeOptionsFor(const RenderOptions& render) {
  ScaffoldDecodeOptions options;
  options.near_plane = render.near_plane;
  options.num_threads = render.num_threads;
  options.appearance_index = render.appearance_index;
  return options;
}

void ViewGaussians::Update(const SplatModel& model, const PinholeCamera& camera, const Rigid3d& cam_from_world,
                           const ScaffoldDecodeOptions& options) {
  if (const auto* cloud = std::get_if<GaussianCloud>(&model)) {
    cloud_ = cloud;
    summary_ = {};
    return;
  }
  decoder_.Decode(std::get<ScaffoldGsModel>(model), camera, cam_from_world, options, &decoded_, &element_index_,
                  &summary_);
  cloud_ = &decoded_;
}

void ViewGaussians::Gather(const std::vector<float>& per_element, std::vector<float>* per_gaussian) const {
  if (!decoded()) {
    *per_gaussian = per_element;
    return;
  }
  per_gaussian->resize(element_index_.size());
  for (std::size_t i = 0; i < element_index_.size(); ++i) {
    if (element_index_[i] >= per_element.size())
      throw std::invalid_argument("ViewGaussians::Gather: " + std::to_string(per_element.size()) +
                                  " per-element values, but the view has element " +
                                  std::to_string(element_index_[i]));
    (*per_gaussian)[i] = per_element[element_index_[i]];
  }
}

void MapRenderer::Render(const SplatModel& model, const PinholeCamera& camera, const Rigid3d& cam_from_world,
                         const RenderOptions& options, RenderResult* result, RenderSummary* summary) {
  view_.Update(model, camera, cam_from_world, DecodeOptionsFor(options));
  renderer_.Render(view_.cloud(), camera, cam_from_world, options, {}, result, summary);
}

void MapRenderer::RenderWithUncertainty(const SplatModel& model, const std::vector<float>& per_element_uncertainty,
                                        const PinholeCamera& camera, const Rigid3d& cam_from_world,
                                        const RenderOptions& options, UncertaintyComposite composite,
                                        RenderResult* result, std::vector<float>* uncertainty,
                                        RenderSummary* summary) {
  if (per_element_uncertainty.size() != NumElements(model))
    throw std::invalid_argument("MapRenderer: " + std::to_string(per_element_uncertainty.size()) +
                                " uncertainty values for a model of " + std::to_string(NumElements(model)) +
                                " elements");
  view_.Update(model, camera, cam_from_world, DecodeOptionsFor(options));
  view_.Gather(per_element_uncertainty, &gathered_);
  ugs::RenderWithUncertainty(renderer_, view_.cloud(), gathered_, camera, cam_from_world, options, composite, result,
                             uncertainty, summary);
}

}  // namespace ugs
