#include "ugs/localize/lifting.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace ugs {

LiftingDepth ParseLiftingDepth(const std::string& name) {
  if (name == "expected") return LiftingDepth::kExpected;
  if (name == "median") return LiftingDepth::kMedian;
  throw std::invalid_argument("lifting depth must be \"expected\" or \"median\", got \"" + name + "\"");
}

const char* LiftingDepthName(LiftingDepth depth) {
  return depth == LiftingDepth::kExpected ? "expected" : "median";
}

std::string LiftingOptions::Validate() const {
  std::ostringstream error;
  if (!(min_alpha >= 0 && min_alpha <= 1)) error << "lifting.min_alpha must be in [0, 1], got " << min_alpha;
  else if (!(border_margin >= 0)) error << "lifting.border_margin must be >= 0, got " << border_margin;
  else if (!(max_relative_depth_step >= 0))
    error << "lifting.max_relative_depth_step must be >= 0, got " << max_relative_depth_step;
  else if (!(max_depth_disagreement >= 0) || !std::isfinite(max_depth_disagreement))
    error << "lifting.max_depth_disagreement must be >= 0 (0: no gate), got " << max_depth_disagreement;
  return error.str();
}

RenderedGeometry RenderedGeometry::FromRender(const RenderResult& render, LiftingDepth depth,
                                              const std::vector<float>* uncertainty) {
  RenderedGeometry geometry;
  geometry.width = render.width;
  geometry.height = render.height;
  geometry.depth = depth == LiftingDepth::kExpected ? render.depth.data() : render.depth_median.data();
  geometry.other_depth = depth == LiftingDepth::kExpected ? render.depth_median.data() : render.depth.data();
  geometry.alpha = render.alpha.data();
  if (uncertainty != nullptr) {
    if (uncertainty->size() != std::size_t(render.width) * render.height)
      throw std::invalid_argument("RenderedGeometry: uncertainty has " + std::to_string(uncertainty->size()) +
                                  " values for a " + std::to_string(render.width) + "x" +
                                  std::to_string(render.height) + " render");
    geometry.uncertainty = uncertainty->data();
  }
  return geometry;
}

namespace {

// Depth at a continuous pixel: bilinear where the 2x2 neighbourhood is one
// surface, else the nearest pixel's. Returns <= 0 where there is none.
double SampleDepth(const RenderedGeometry& g, double u, double v, double max_step) {
  const int x0 = std::clamp(int(std::floor(u)), 0, g.width - 1);
  const int y0 = std::clamp(int(std::floor(v)), 0, g.height - 1);
  const int x1 = std::min(x0 + 1, g.width - 1);
  const int y1 = std::min(y0 + 1, g.height - 1);
  const double fx = std::clamp(u - x0, 0.0, 1.0);
  const double fy = std::clamp(v - y0, 0.0, 1.0);
  const double d00 = g.depth[y0 * g.width + x0], d10 = g.depth[y0 * g.width + x1];
  const double d01 = g.depth[y1 * g.width + x0], d11 = g.depth[y1 * g.width + x1];
  const double lo = std::min({d00, d10, d01, d11});
  const double hi = std::max({d00, d10, d01, d11});
  if (lo > 0 && hi - lo <= max_step * lo) {
    return (1 - fy) * ((1 - fx) * d00 + fx * d10) + fy * ((1 - fx) * d01 + fx * d11);
  }
  const int xn = std::clamp(int(std::lround(u)), 0, g.width - 1);
  const int yn = std::clamp(int(std::lround(v)), 0, g.height - 1);
  return g.depth[yn * g.width + xn];
}

}  // namespace

bool LiftPixel(const Eigen::Vector2d& render_pixel, const RenderedGeometry& geometry, const PinholeCamera& camera,
               const Rigid3d& cam_from_world, const LiftingOptions& options, LiftedPoint* lifted) {
  const double u = render_pixel.x(), v = render_pixel.y();
  if (!std::isfinite(u) || !std::isfinite(v)) return false;
  const double margin = options.border_margin;
  // Pixel centres span [0, W - 1]; the margin is measured from them.
  if (u < margin || v < margin || u > geometry.width - 1 - margin || v > geometry.height - 1 - margin)
    return false;
  const int xn = std::clamp(int(std::lround(u)), 0, geometry.width - 1);
  const int yn = std::clamp(int(std::lround(v)), 0, geometry.height - 1);
  const std::size_t nearest = std::size_t(yn) * geometry.width + xn;
  if (!(geometry.alpha[nearest] >= options.min_alpha)) return false;
  if (options.max_depth_disagreement > 0 && geometry.other_depth != nullptr) {
    const double a = geometry.depth[nearest], b = geometry.other_depth[nearest];
    if (!(std::abs(a - b) <= options.max_depth_disagreement * std::min(a, b))) return false;
  }
  const double z = SampleDepth(geometry, u, v, options.max_relative_depth_step);
  if (!(z > 0) || !std::isfinite(z)) return false;
  const Eigen::Vector3d point_in_cam(z * (u - camera.cx) / camera.fx, z * (v - camera.cy) / camera.fy, z);
  lifted->point3D_in_world = cam_from_world.Inverse() * point_in_cam;
  lifted->depth = z;
  lifted->uncertainty = geometry.uncertainty != nullptr ? geometry.uncertainty[nearest] : 0.0;
  return true;
}

}  // namespace ugs
