// An "imperfect" copy of a Gaussian map that imitates what training leaves
// behind: geometry is accurate where many training views constrain it and
// loose where few do, plus floaters in free space near poorly seen surfaces.
// The view counts come from renders of the clean map (median depth), so
// occlusion is that of the map itself.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "ugs/formats/camera.h"
#include "ugs/formats/camera_set.h"
#include "ugs/formats/gaussians.h"
#include "ugs/formats/pose.h"
#include "ugs/render/rasterizer.h"

namespace ugs {

// Which training views see each Gaussian.
struct ViewCoverage {
  std::vector<int> view_counts;     // per Gaussian: number of views that see it
  std::vector<int> primary_view;    // the seeing view closest to it; -1 if none
  std::vector<float> primary_depth; // its depth in that view (metres)

  explicit ViewCoverage(std::size_t num_gaussians = 0)
      : view_counts(num_gaussians, 0), primary_view(num_gaussians, -1), primary_depth(num_gaussians, 0.f) {}
};

struct VisibilityTest {
  double near_plane = 0.01;  // metres; must match the render's near plane
  // A Gaussian is occluded when its depth exceeds the rendered median depth at
  // its pixel by more than depth_tolerance + depth_tolerance_pixels * z / fx:
  // the second term is the depth spread one pixel covers at grazing angles,
  // so coarse renders do not lose surfaces to their own neighbours.
  double depth_tolerance = 0.05;
  double depth_tolerance_pixels = 6.0;
  // For clouds of oriented discs (the built-in scene: each rotation's z axis,
  // the axis of the smallest scale, points into free space): a view from
  // behind a disc does not count. Without it an object's far side leaks in
  // at its silhouette, where the median depth is that of the background.
  bool oriented_discs = false;

  std::string Validate() const;
};

// The test for clouds of oriented discs, such as the built-in scene.
inline VisibilityTest OrientedDiscVisibility() {
  VisibilityTest test;
  test.oriented_discs = true;
  return test;
}

// Adds one view to coverage: Gaussian i counts as seen when its mean lies in
// front of the near plane, projects to a pixel of the image, is not occluded
// at that pixel (see VisibilityTest; a pixel whose median depth is 0, i.e.
// never half opaque, occludes nothing) and, with oriented_discs, faces the
// camera. render must be the clean map rendered from this view.
void AccumulateViewCoverage(const GaussianCloud& cloud, const PinholeCamera& camera, const Rigid3d& cam_from_world,
                            const RenderResult& render, int view_index, const VisibilityTest& test,
                            ViewCoverage* coverage);

struct ImperfectMapOptions {
  // Displacement along the Gaussian's primary viewing ray (from the centre of
  // its primary view, or of the nearest training camera if no view sees it):
  // normal noise with sigma = displacement_floor + displacement_at_one_view /
  // max(views, 1) ^ displacement_exponent.
  double displacement_floor = 0.001;       // metres
  double displacement_at_one_view = 0.08;  // metres
  double displacement_exponent = 1.0;
  // Standard deviation of the log-scale jitter for a Gaussian seen once; it
  // shrinks to a quarter of that with many views.
  double log_scale_jitter = 0.1;
  // Small semi-transparent Gaussians in free space in front of poorly seen
  // surfaces (those seen by 1..floater_max_views views).
  int num_floaters = 300;
  int floater_max_views = 2;

  std::string Validate() const;
};

struct ImperfectMap {
  // The input Gaussians perturbed, in the same order, then the floaters.
  GaussianCloud cloud;
  std::size_t num_floaters = 0;
  // Per input Gaussian: signed displacement along its primary ray (metres).
  std::vector<float> displacement;
};

// Sigma of the displacement applied to a Gaussian seen by `views` views.
double DisplacementSigma(const ImperfectMapOptions& options, int views);

// Throws std::invalid_argument on invalid options or when coverage does not
// match clean.
ImperfectMap MakeImperfectMap(const GaussianCloud& clean, const CameraSet& training_views,
                              const ViewCoverage& coverage, const ImperfectMapOptions& options, std::uint64_t seed);

}  // namespace ugs
