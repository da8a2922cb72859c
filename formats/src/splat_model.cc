#include "ugs/formats/splat_model.h"

namespace ugs {

SplatModelKind KindOf(const SplatModel& model) {
  return std::holds_alternative<ScaffoldGsModel>(model) ? SplatModelKind::kScaffoldGs : SplatModelKind::kGaussians;
}

const char* SplatModelKindName(SplatModelKind kind) {
  return kind == SplatModelKind::kScaffoldGs ? "scaffold-gs" : "gaussians";
}

std::size_t NumElements(const SplatModel& model) {
  if (const auto* scaffold = std::get_if<ScaffoldGsModel>(&model)) return scaffold->num_neural_gaussians();
  return std::get<GaussianCloud>(model).size();
}

std::string ValidateSplatModel(const SplatModel& model) {
  return std::visit([](const auto& m) { return m.Validate(); }, model);
}

std::size_t ByteSize(const SplatModel& model) {
  return std::visit([](const auto& m) { return m.ByteSize(); }, model);
}

std::string DescribeSplatModel(const SplatModel& model) {
  if (const auto* scaffold = std::get_if<ScaffoldGsModel>(&model)) {
    return std::to_string(scaffold->num_anchors()) + " Scaffold-GS anchors x " +
           std::to_string(scaffold->config.n_offsets) + " offsets";
  }
  const GaussianCloud& cloud = std::get<GaussianCloud>(model);
  return std::to_string(cloud.size()) + " Gaussians (SH degree " + std::to_string(cloud.sh_degree) + ")";
}

}  // namespace ugs
