// TriangulationOptions::Validate and the checks of the input views.
#include "options.h"

#include <cmath>
#include <sstream>
#include <stdexcept>

namespace ugs {
namespace {

template <typename T>
std::string Bad(const char* field, T value, const char* requirement) {
  std::ostringstream s;
  s << "TriangulationOptions::" << field << " is " << value << "; it must be " << requirement;
  return s.str();
}

std::string Size(int width, int height) { return std::to_string(width) + "x" + std::to_string(height); }

}  // namespace

std::string TriangulationOptions::Validate() const {
  if (neighbours < 1) return Bad("neighbours", neighbours, "at least 1");
  if (max_features < 1) return Bad("max_features", max_features, "at least 1");
  if (!(sift_contrast_threshold > 0) || !std::isfinite(sift_contrast_threshold)) {
    return Bad("sift_contrast_threshold", sift_contrast_threshold, "positive and finite");
  }
  if (sift_upsample_max_width < 0) return Bad("sift_upsample_max_width", sift_upsample_max_width, "0 or positive");
  if (!(ratio_test > 0 && ratio_test <= 1)) return Bad("ratio_test", ratio_test, "in (0, 1]");
  if (!(max_epipolar_error_px > 0) || !std::isfinite(max_epipolar_error_px)) {
    return Bad("max_epipolar_error_px", max_epipolar_error_px, "positive and finite");
  }
  if (!(max_reprojection_error_px > 0) || !std::isfinite(max_reprojection_error_px)) {
    return Bad("max_reprojection_error_px", max_reprojection_error_px, "positive and finite");
  }
  if (!(min_triangulation_angle_deg >= 0 && min_triangulation_angle_deg < 90)) {
    return Bad("min_triangulation_angle_deg", min_triangulation_angle_deg, "in [0, 90)");
  }
  if (min_track_length < 2) return Bad("min_track_length", min_track_length, "at least 2");
  if (num_threads < 0) return Bad("num_threads", num_threads, "0 (TBB's default) or positive");
  return {};
}

namespace triangulation_internal {

void CheckViews(const std::vector<TriangulationView>& views) {
  if (views.size() < 2) {
    throw std::invalid_argument("TriangulatePoints: needs at least 2 views, got " + std::to_string(views.size()));
  }
  for (std::size_t i = 0; i < views.size(); ++i) {
    const TriangulationView& v = views[i];
    const std::string where = "TriangulatePoints: view " + std::to_string(i) + ": ";
    if (const std::string error = v.camera.Validate(); !error.empty()) {
      throw std::invalid_argument(where + "camera is invalid: " + error);
    }
    if (!v.camera.distortion.IsZero()) {
      throw std::invalid_argument(where + "camera has distortion (k1 " + std::to_string(v.camera.distortion.k1) +
                                  "); undistort the image (UndistortImage) and pass camera.WithoutDistortion()");
    }
    const Eigen::Vector4d q = v.cam_from_world.rotation.coeffs();
    if (!q.allFinite() || !v.cam_from_world.translation.allFinite() || std::abs(q.norm() - 1) > 1e-4) {
      throw std::invalid_argument(where + "cam_from_world is not a finite rigid pose");
    }
    if (v.image == nullptr) throw std::invalid_argument(where + "image is null");
    const Image& image = *v.image;
    if (image.channels != 1 && image.channels != 3) {
      throw std::invalid_argument(where + "image has " + std::to_string(image.channels) +
                                  " channels; it must have 1 (grey) or 3 (RGB)");
    }
    if (image.data.size() != std::size_t(image.width) * image.height * image.channels) {
      throw std::invalid_argument(where + "image holds " + std::to_string(image.data.size()) + " values, not " +
                                  Size(image.width, image.height) + "x" + std::to_string(image.channels));
    }
    if (image.width != v.camera.width || image.height != v.camera.height) {
      throw std::invalid_argument(where + "image is " + Size(image.width, image.height) + " but the camera is " +
                                  Size(v.camera.width, v.camera.height));
    }
    if (v.mask != nullptr) {
      const Image& mask = *v.mask;
      if (mask.channels != 1 || mask.width != image.width || mask.height != image.height ||
          mask.data.size() != std::size_t(mask.width) * mask.height) {
        throw std::invalid_argument(where + "mask is " + Size(mask.width, mask.height) + "x" +
                                    std::to_string(mask.channels) + "; it must be " +
                                    Size(image.width, image.height) + "x1 like the image");
      }
    }
  }
}

}  // namespace triangulation_internal
}  // namespace ugs
