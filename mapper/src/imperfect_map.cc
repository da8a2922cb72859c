#include "ugs/mapper/imperfect_map.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "ugs/mapper/counter_random.h"

namespace ugs {
namespace {

std::string Invalid(const char* owner, const char* field, const char* rule, double value) {
  std::ostringstream out;
  out << owner << "." << field << " must be " << rule << " (is " << value << ").";
  return out.str();
}

bool IsFinite(double v) { return std::isfinite(v); }

Eigen::Vector3d MeanOf(const GaussianCloud& cloud, std::size_t i) {
  return Eigen::Vector3d(cloud.means[3 * i], cloud.means[3 * i + 1], cloud.means[3 * i + 2]);
}

// Whether the camera is on the side Gaussian i's disc normal (its rotation's
// z axis) points to.
bool FacesCamera(const GaussianCloud& cloud, std::size_t i, const Eigen::Vector3d& camera_centre) {
  const float* q = &cloud.rotations[4 * i];  // w x y z, not normalised
  const double w = q[0], x = q[1], y = q[2], z = q[3];
  // Third column of the rotation matrix of q, times |q|^2 (the sign is all
  // that matters).
  const Eigen::Vector3d normal(2 * (x * z + w * y), 2 * (y * z - w * x), w * w - x * x - y * y + z * z);
  return normal.dot(camera_centre - MeanOf(cloud, i)) > 0;
}

// Centre of the camera that defines Gaussian i's viewing ray: its primary
// view, or the nearest training camera when no view sees it.
Eigen::Vector3d RayOrigin(const std::vector<Eigen::Vector3d>& camera_centres, const ViewCoverage& coverage,
                          const Eigen::Vector3d& mean, std::size_t i) {
  const int primary = coverage.primary_view[i];
  if (primary >= 0 && primary < int(camera_centres.size())) return camera_centres[primary];
  std::size_t nearest = 0;
  double best = std::numeric_limits<double>::infinity();
  for (std::size_t v = 0; v < camera_centres.size(); ++v) {
    const double d = (camera_centres[v] - mean).squaredNorm();
    if (d < best) best = d, nearest = v;
  }
  return camera_centres[nearest];
}

// Candidates for floaters: Gaussians seen by 1..max_views views; failing
// that, those seen by the fewest views (so a well covered scene still gets
// its floaters near its least covered part).
std::vector<std::size_t> FloaterAnchors(const ViewCoverage& coverage, int max_views) {
  std::vector<std::size_t> anchors;
  for (std::size_t i = 0; i < coverage.view_counts.size(); ++i) {
    const int n = coverage.view_counts[i];
    if (n >= 1 && n <= max_views) anchors.push_back(i);
  }
  if (!anchors.empty()) return anchors;
  int fewest = std::numeric_limits<int>::max();
  for (int n : coverage.view_counts)
    if (n >= 1) fewest = std::min(fewest, n);
  for (std::size_t i = 0; i < coverage.view_counts.size(); ++i)
    if (coverage.view_counts[i] == fewest || fewest == std::numeric_limits<int>::max()) anchors.push_back(i);
  return anchors;
}

void AppendFloater(const GaussianCloud& clean, const std::vector<Eigen::Vector3d>& camera_centres,
                   const ViewCoverage& coverage, std::size_t anchor, const CounterRandom& random,
                   GaussianCloud* out) {
  const Eigen::Vector3d surface = MeanOf(clean, anchor);
  const Eigen::Vector3d origin = RayOrigin(camera_centres, coverage, surface, anchor);
  const Eigen::Vector3d to_surface = surface - origin;
  const double length = to_surface.norm();
  // In free space just in front of the surface, on the ray of the one view
  // that saw it: where only that view could have told the optimiser it is
  // empty. (Farther out, other views see the space and training would have
  // removed the floater.)
  const double back_off = std::min(random.Uniform(0, 0.03, 0.25), 0.5 * length);
  Eigen::Vector3d position = surface - back_off * to_surface / std::max(length, 1e-9);
  for (int c = 0; c < 3; ++c) position[c] += 0.015 * random.Normal(1 + c);

  Eigen::Quaterniond q(random.Normal(4), random.Normal(5), random.Normal(6), random.Normal(7));
  q.normalize();
  if (q.w() < 0) q.coeffs() *= -1.0;
  const double opacity = random.Uniform(8, 0.15, 0.5);
  const double size = random.Uniform(9, 0.006, 0.025);

  for (int c = 0; c < 3; ++c) out->means.push_back(float(position[c]));
  for (int c = 0; c < 3; ++c) out->log_scales.push_back(float(std::log(size * random.Uniform(10 + c, 0.6, 1.4))));
  out->rotations.insert(out->rotations.end(), {float(q.w()), float(q.x()), float(q.y()), float(q.z())});
  out->opacity_logits.push_back(float(std::log(opacity / (1.0 - opacity))));
  // Floaters take roughly the colour of what they float in front of: that
  // is how an optimiser explains a surface it cannot pin down.
  const int k_count = clean.num_sh_coefficients();
  for (int c = 0; c < 3; ++c)
    out->sh.push_back(float(clean.sh[(anchor * k_count) * 3 + c] + 0.3 * random.Normal(16 + c)));
  for (int k = 3; k < 3 * k_count; ++k) out->sh.push_back(0.f);
}

}  // namespace

std::string VisibilityTest::Validate() const {
  if (!IsFinite(near_plane) || near_plane <= 0) return Invalid("VisibilityTest", "near_plane", "> 0", near_plane);
  if (!IsFinite(depth_tolerance) || depth_tolerance < 0)
    return Invalid("VisibilityTest", "depth_tolerance", ">= 0", depth_tolerance);
  if (!IsFinite(depth_tolerance_pixels) || depth_tolerance_pixels < 0)
    return Invalid("VisibilityTest", "depth_tolerance_pixels", ">= 0", depth_tolerance_pixels);
  return "";
}

std::string ImperfectMapOptions::Validate() const {
  if (!IsFinite(displacement_floor) || displacement_floor < 0)
    return Invalid("ImperfectMapOptions", "displacement_floor", ">= 0", displacement_floor);
  if (!IsFinite(displacement_at_one_view) || displacement_at_one_view < 0)
    return Invalid("ImperfectMapOptions", "displacement_at_one_view", ">= 0", displacement_at_one_view);
  if (!IsFinite(displacement_exponent) || displacement_exponent < 0)
    return Invalid("ImperfectMapOptions", "displacement_exponent", ">= 0", displacement_exponent);
  if (!IsFinite(log_scale_jitter) || log_scale_jitter < 0)
    return Invalid("ImperfectMapOptions", "log_scale_jitter", ">= 0", log_scale_jitter);
  if (num_floaters < 0) return Invalid("ImperfectMapOptions", "num_floaters", ">= 0", num_floaters);
  if (floater_max_views < 1) return Invalid("ImperfectMapOptions", "floater_max_views", ">= 1", floater_max_views);
  return "";
}

double DisplacementSigma(const ImperfectMapOptions& options, int views) {
  return options.displacement_floor +
         options.displacement_at_one_view / std::pow(double(std::max(views, 1)), options.displacement_exponent);
}

void AccumulateViewCoverage(const GaussianCloud& cloud, const PinholeCamera& camera, const Rigid3d& cam_from_world,
                            const RenderResult& render, int view_index, const VisibilityTest& test,
                            ViewCoverage* coverage) {
  if (const std::string error = test.Validate(); !error.empty()) throw std::invalid_argument(error);
  const std::size_t n = cloud.size();
  if (coverage->view_counts.size() != n || coverage->primary_view.size() != n || coverage->primary_depth.size() != n)
    throw std::invalid_argument("AccumulateViewCoverage: coverage holds " +
                                std::to_string(coverage->view_counts.size()) + " Gaussians, the cloud " +
                                std::to_string(n) + ".");
  if (render.width != camera.width || render.height != camera.height ||
      render.depth_median.size() != std::size_t(camera.width) * camera.height)
    throw std::invalid_argument("AccumulateViewCoverage: the render is " + std::to_string(render.width) + "x" +
                                std::to_string(render.height) + ", the camera " + std::to_string(camera.width) +
                                "x" + std::to_string(camera.height) + ".");
  const Eigen::Matrix3d rotation = cam_from_world.rotation.toRotationMatrix();
  const Eigen::Vector3d translation = cam_from_world.translation;
  const double tolerance_per_metre = test.depth_tolerance_pixels / camera.fx;
  const Eigen::Vector3d camera_centre = CameraCentreInWorld(cam_from_world);

  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 4096), [&](const tbb::blocked_range<std::size_t>& range) {
    for (std::size_t i = range.begin(); i != range.end(); ++i) {
      const Eigen::Vector3d p = rotation * MeanOf(cloud, i) + translation;
      const double z = p.z();
      if (!(z > test.near_plane)) continue;
      // Nearest pixel centre; centres sit at integer coordinates (camera.h).
      const long px = std::lround(camera.fx * p.x() / z + camera.cx);
      const long py = std::lround(camera.fy * p.y() / z + camera.cy);
      if (px < 0 || py < 0 || px >= camera.width || py >= camera.height) continue;
      if (test.oriented_discs && !FacesCamera(cloud, i, camera_centre)) continue;
      const float median = render.depth_median[std::size_t(py) * camera.width + px];
      if (median > 0 && z > median + test.depth_tolerance + tolerance_per_metre * z) continue;
      ++coverage->view_counts[i];
      // Strict comparison: on ties the earlier view stays primary, so the
      // result depends only on the view order.
      if (coverage->primary_view[i] < 0 || z < coverage->primary_depth[i]) {
        coverage->primary_view[i] = view_index;
        coverage->primary_depth[i] = float(z);
      }
    }
  });
}

ImperfectMap MakeImperfectMap(const GaussianCloud& clean, const CameraSet& training_views,
                              const ViewCoverage& coverage, const ImperfectMapOptions& options, std::uint64_t seed) {
  if (const std::string error = options.Validate(); !error.empty()) throw std::invalid_argument(error);
  const std::size_t n = clean.size();
  if (coverage.view_counts.size() != n || coverage.primary_view.size() != n)
    throw std::invalid_argument("MakeImperfectMap: coverage holds " + std::to_string(coverage.view_counts.size()) +
                                " Gaussians, the clean map " + std::to_string(n) + ".");
  if (training_views.images.empty()) throw std::invalid_argument("MakeImperfectMap: no training views.");

  std::vector<Eigen::Vector3d> camera_centres;
  for (const PosedImage& image : training_views.images)
    camera_centres.push_back(CameraCentreInWorld(image.cam_from_world));

  ImperfectMap result;
  result.cloud = clean;
  result.displacement.assign(n, 0.f);
  const CounterRandom random(seed ^ 0x1b9e37f0a5c3d2e1ull);

  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 4096), [&](const tbb::blocked_range<std::size_t>& range) {
    for (std::size_t i = range.begin(); i != range.end(); ++i) {
      const CounterRandom r = random.Key({std::int64_t(i)});
      const int views = coverage.view_counts[i];
      const Eigen::Vector3d mean = MeanOf(clean, i);
      const Eigen::Vector3d ray = (mean - RayOrigin(camera_centres, coverage, mean, i)).normalized();
      // Depth along the viewing ray is what few views pin down worst.
      const double shift = DisplacementSigma(options, views) * r.Normal(0);
      for (int c = 0; c < 3; ++c) result.cloud.means[3 * i + c] = float(mean[c] + shift * ray[c]);
      result.displacement[i] = float(shift);
      const double jitter = options.log_scale_jitter * (0.25 + 0.75 / std::max(views, 1));
      for (int c = 0; c < 3; ++c) result.cloud.log_scales[3 * i + c] += float(jitter * r.Normal(1 + c));
    }
  });

  if (options.num_floaters > 0) {
    const std::vector<std::size_t> anchors = FloaterAnchors(coverage, options.floater_max_views);
    if (!anchors.empty()) {
      const CounterRandom floater_random = random.Key({-1});
      for (int f = 0; f < options.num_floaters; ++f) {
        const CounterRandom r = floater_random.Key({f});
        const std::size_t anchor = anchors[std::min(anchors.size() - 1, std::size_t(r.Uniform(100) * anchors.size()))];
        AppendFloater(clean, camera_centres, coverage, anchor, r, &result.cloud);
      }
      result.num_floaters = std::size_t(options.num_floaters);
    }
  }
  return result;
}

}  // namespace ugs
