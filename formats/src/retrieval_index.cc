#include "ugs/formats/retrieval_index.h"

#include <cmath>

#include "finite_values.h"

namespace ugs {
namespace {

// Descriptors are stored as written; a norm this far from 1 is not one the
// writer produced (float rounding of a 8192-vector stays far below it).
constexpr double kUnitNormTolerance = 1e-3;
constexpr int kMaxWords = 1024;
constexpr int kMaxFeatureDim = 1024;

}  // namespace

std::string RetrievalIndex::Validate() const {
  if (recipe != kVladRootSiftRecipe) {
    return "recipe \"" + recipe + "\" is not one this build computes (\"" + kVladRootSiftRecipe + "\")";
  }
  if (source != "photos" && source != "renders") return "source \"" + source + "\" is not photos or renders";
  if (working_width < 16 || working_width > kMaxImageSide) {
    return "working_width " + std::to_string(working_width) + " is outside 16.." + std::to_string(kMaxImageSide);
  }
  if (num_words < 1 || num_words > kMaxWords) {
    return "num_words " + std::to_string(num_words) + " is outside 1.." + std::to_string(kMaxWords);
  }
  if (feature_dim < 1 || feature_dim > kMaxFeatureDim) {
    return "feature_dim " + std::to_string(feature_dim) + " is outside 1.." + std::to_string(kMaxFeatureDim);
  }
  if (vocabulary.size() != descriptor_dim()) {
    return "vocabulary holds " + std::to_string(vocabulary.size()) + " values, not num_words x feature_dim = " +
           std::to_string(descriptor_dim());
  }
  if (descriptors.size() != views.size() * descriptor_dim()) {
    return "descriptors hold " + std::to_string(descriptors.size()) + " values, not views x num_words x feature_dim = " +
           std::to_string(views.size() * descriptor_dim());
  }
  if (std::string e = formats_internal::FirstNonFinite("vocabulary", vocabulary); !e.empty()) return e;
  if (std::string e = formats_internal::FirstNonFinite("descriptors", descriptors); !e.empty()) return e;
  for (std::size_t v = 0; v < views.size(); ++v) {
    const RetrievalView& view = views[v];
    const std::string at = "views[" + std::to_string(v) + "]";
    if (view.name.empty()) return at + ".name is empty";
    if (std::string e = view.camera.Validate(); !e.empty()) return at + ".camera: " + e;
    if (!view.camera.distortion.IsZero()) return at + ".camera has distortion (views are stored undistorted)";
    if (!view.cam_from_world.rotation.coeffs().allFinite() || !view.cam_from_world.translation.allFinite()) {
      return at + ".cam_from_world is not finite";
    }
    if (std::abs(view.cam_from_world.rotation.norm() - 1) > 1e-9) {
      return at + ".cam_from_world's quaternion has norm " + std::to_string(view.cam_from_world.rotation.norm()) +
             ", not 1";
    }
    double norm2 = 0;
    for (std::size_t i = 0; i < descriptor_dim(); ++i) {
      const double x = descriptors[v * descriptor_dim() + i];
      norm2 += x * x;
    }
    if (norm2 != 0 && std::abs(std::sqrt(norm2) - 1) > kUnitNormTolerance) {
      return "descriptors of " + at + " have norm " + std::to_string(std::sqrt(norm2)) + ", not 1 (or 0)";
    }
  }
  return "";
}

}  // namespace ugs
