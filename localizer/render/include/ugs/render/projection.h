// EWA projection of one 3D Gaussian to the image (INRIA 3DGS, method-notes
// section 5), in float as the CUDA code does.
#pragma once

#include <cstdint>

#include "ugs/formats/camera.h"
#include "ugs/formats/gaussians.h"
#include "ugs/formats/pose.h"
#include "ugs/render/rasterizer.h"

namespace ugs {

// A camera in the float form the projection uses.
struct ProjectionCamera {
  float rotation[9];     // cam_from_world R, row-major
  float translation[3];  // cam_from_world t
  float centre[3];       // camera centre in the world (for SH directions)
  float fx, fy, cx, cy;
  int width, height;
  // tx/tz and ty/tz are clamped to [-lim_neg, lim_pos] before the Jacobian;
  // INRIA's 1.3 tan(fov/2) generalised to an off-centre principal point.
  float lim_x_neg, lim_x_pos, lim_y_neg, lim_y_pos;
  float near_plane;
};

ProjectionCamera MakeProjectionCamera(const PinholeCamera& camera, const Rigid3d& cam_from_world,
                                      double near_plane);

struct ProjectedGaussian {
  float mean_x, mean_y;              // pixel coordinates (project convention)
  float conic_a, conic_b, conic_c;   // inverse 2D covariance
  float cov_a, cov_b, cov_c;         // dilated 2D covariance
  float opacity;                     // sigmoid(logit)
  float depth;                       // view-space z
  float radius;                      // footprint half-width in pixels
  // Pixel footprint: columns [x_min, x_max], rows [y_min, y_max], inclusive,
  // already clipped to the image; a pixel centre inside the square
  // |u - mean_x| <= radius, |v - mean_y| <= radius.
  int32_t x_min, x_max, y_min, y_max;
};

// Projects Gaussian i. Returns false when it is culled (behind the near
// plane, degenerate 2D covariance, zero radius, footprint outside the image,
// or, with the opacity-aware extent, opacity below 1/255).
bool ProjectGaussian(const GaussianCloud& cloud, std::size_t i, const ProjectionCamera& camera,
                     const RenderOptions& options, ProjectedGaussian* out);

}  // namespace ugs
