#include "ugs/render/uncertainty_render.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace ugs {

UncertaintyComposite ParseUncertaintyComposite(const std::string& name) {
  if (name == "paper") return UncertaintyComposite::kPaperEq7;
  if (name == "released") return UncertaintyComposite::kReleasedCode;
  throw std::invalid_argument("uncertainty composite must be \"paper\" or \"released\", got \"" + name + "\"");
}

const char* UncertaintyCompositeName(UncertaintyComposite composite) {
  return composite == UncertaintyComposite::kPaperEq7 ? "paper" : "released";
}

std::vector<float> DepthWeightedValues(const GaussianCloud& cloud, const std::vector<float>& per_gaussian,
                                       const Rigid3d& cam_from_world) {
  if (per_gaussian.size() != cloud.size())
    throw std::invalid_argument("uncertainty: " + std::to_string(per_gaussian.size()) + " values for " +
                                std::to_string(cloud.size()) + " Gaussians");
  const Eigen::Vector3d r_z = cam_from_world.rotation.toRotationMatrix().row(2).transpose();
  const double t_z = cam_from_world.translation.z();
  std::vector<float> values(cloud.size());
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    if (!std::isfinite(per_gaussian[i]))
      throw std::invalid_argument("uncertainty[" + std::to_string(i) + "] is not finite");
    const double z = r_z.x() * cloud.means[3 * i] + r_z.y() * cloud.means[3 * i + 1] +
                     r_z.z() * cloud.means[3 * i + 2] + t_z;
    values[i] = static_cast<float>(per_gaussian[i] * std::max(z, 0.0));
  }
  return values;
}

std::vector<float> CompositeUncertainty(const RenderResult& render, int channel, UncertaintyComposite composite) {
  if (channel < 0 || channel >= render.num_extra)
    throw std::invalid_argument("uncertainty: extra channel " + std::to_string(channel) + " of " +
                                std::to_string(render.num_extra));
  const std::size_t pixels = render.alpha.size();
  const auto composite_at = [&](std::size_t p) { return render.extra[p * render.num_extra + channel]; };
  std::vector<float> u(pixels, 0.0f);
  if (composite == UncertaintyComposite::kPaperEq7) {
    for (std::size_t p = 0; p < pixels; ++p)
      if (render.n_contrib[p] > 0) u[p] = composite_at(p) / static_cast<float>(render.n_contrib[p]);
    return u;
  }
  float min_composite = std::numeric_limits<float>::infinity();
  for (std::size_t p = 0; p < pixels; ++p)
    if (render.n_contrib[p] > 0) min_composite = std::min(min_composite, composite_at(p));
  for (std::size_t p = 0; p < pixels; ++p) {
    if (render.n_contrib[p] == 0) continue;
    u[p] = std::log((composite_at(p) - min_composite + 1e-6f) / static_cast<float>(render.n_contrib[p]));
  }
  return u;
}

void RenderWithUncertainty(Renderer& renderer, const GaussianCloud& cloud, const std::vector<float>& per_gaussian,
                           const PinholeCamera& camera, const Rigid3d& cam_from_world, const RenderOptions& options,
                           UncertaintyComposite composite, RenderResult* result, std::vector<float>* uncertainty,
                           RenderSummary* summary) {
  const std::vector<float> values = DepthWeightedValues(cloud, per_gaussian, cam_from_world);
  renderer.Render(cloud, camera, cam_from_world, options, ExtraChannels{1, values.data()}, result, summary);
  *uncertainty = CompositeUncertainty(*result, 0, composite);
}

}  // namespace ugs
