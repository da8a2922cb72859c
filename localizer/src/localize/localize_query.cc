#include <exception>

#include "ugs/formats/image.h"
#include "ugs/localizer.h"

namespace ugs {

LocalizeResult LocalizeQuery(const Localizer& localizer, const Query& query, const LocalizeOptions& options) {
  std::vector<Rigid3d> priors;
  for (const PosePrior& p : query.priors) priors.push_back(p.cam_from_world);
  Image image;
  try {
    image = ReadImage(query.image_path);
  } catch (const std::exception& e) {
    LocalizeResult failed;
    failed.status = QueryStatus::kFailed;
    failed.reason = e.what();
    if (!priors.empty()) failed.cam_from_world = priors.front();
    return failed;
  }
  return localizer.Refine(image, query.camera, priors, options);
}

}  // namespace ugs
