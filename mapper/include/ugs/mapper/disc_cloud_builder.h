// Builds a GaussianCloud of flat Gaussians ("discs") covering analytic
// surfaces: two scales along the surface, a tiny one along the normal, the
// rotation aligning the disc to the surface. The built-in scene is made of
// these; every random choice is keyed by (surface, sample indices) so output
// is independent of call order.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "ugs/formats/gaussians.h"
#include "ugs/mapper/counter_random.h"

namespace ugs {

// A sample on a surface: where it is, how the surface is oriented there, and
// surface coordinates (metres) for textures.
struct SurfacePoint {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();  // unit, towards free space
  Eigen::Vector3d tangent_u = Eigen::Vector3d::UnitX();  // unit; u x v = normal
  Eigen::Vector3d tangent_v = Eigen::Vector3d::UnitY();
  double u = 0, v = 0;
};

// Albedo (RGB in [0, 1]) at a surface point; `random` is the surface's own
// texture stream.
using SurfaceTexture = std::function<Eigen::Vector3d(const SurfacePoint& point, const CounterRandom& random)>;
// False where no disc should be placed (e.g. floor hidden under a box).
using SurfaceMask = std::function<bool(const Eigen::Vector3d& position)>;

struct DiscStyle {
  // Disc standard deviation along the surface, as a fraction of the spacing:
  // 0.6 makes neighbouring discs overlap into an opaque surface.
  double tangent_sigma_factor = 0.6;
  double normal_sigma = 0.001;  // metres
  double min_opacity = 0.92, max_opacity = 0.98;
  // Standard deviation of the SH band-1 coefficients (a little view
  // dependence); unused for SH degree 0.
  double sh_rest_sigma = 0.03;
};

class DiscCloudBuilder {
 public:
  // spacing: distance in metres between neighbouring discs.
  DiscCloudBuilder(std::uint64_t seed, double spacing, int sh_degree, DiscStyle style = {});

  // Registers a named surface and returns its id (0, 1, ... in call order).
  int AddSurface(const std::string& name);

  // The rectangle origin + [0, extent_u] axis_u + [0, extent_v] axis_v; the
  // discs face axis_u x axis_v (axes unit and orthogonal).
  void AddRectangle(int surface, const Eigen::Vector3d& origin, const Eigen::Vector3d& axis_u,
                    const Eigen::Vector3d& axis_v, double extent_u, double extent_v, const SurfaceTexture& texture,
                    const SurfaceMask& mask = {});
  // The side of a vertical cylinder (axis +z), facing outwards.
  void AddCylinderSide(int surface, const Eigen::Vector3d& base_centre, double radius, double height,
                       const SurfaceTexture& texture);
  // A horizontal disc of the given radius facing +z (facing_up) or -z.
  void AddHorizontalCircle(int surface, const Eigen::Vector3d& centre, double radius, bool facing_up,
                           const SurfaceTexture& texture);
  // A sphere, facing outwards, without the cap below min_latitude (radians;
  // -pi/2 keeps everything) where it rests on something.
  void AddSphere(int surface, const Eigen::Vector3d& centre, double radius, double min_latitude,
                 const SurfaceTexture& texture);

  // Shading baked into the albedo (the scene has no lighting model):
  // ambient + diffuse from a point lamp.
  void SetLamp(const Eigen::Vector3d& lamp_position) { lamp_ = lamp_position; }

  const GaussianCloud& cloud() const { return cloud_; }
  const std::vector<std::uint16_t>& surface_of() const { return surface_of_; }
  const std::vector<std::string>& surface_names() const { return surface_names_; }
  double spacing() const { return spacing_; }

  // Moves the result out (the builder is empty afterwards).
  GaussianCloud TakeCloud();
  std::vector<std::uint16_t> TakeSurfaceOf() { return std::move(surface_of_); }

 private:
  // Appends one disc; (key_a, key_b) identify the sample within the surface.
  void AddDisc(int surface, const SurfacePoint& point, std::int64_t key_a, std::int64_t key_b,
               const SurfaceTexture& texture);
  Eigen::Vector3d Shade(const SurfacePoint& point, const Eigen::Vector3d& albedo) const;

  CounterRandom disc_random_;
  CounterRandom texture_random_;
  double spacing_;
  DiscStyle style_;
  Eigen::Vector3d lamp_ = Eigen::Vector3d(0, 0, 2.9);
  GaussianCloud cloud_;
  std::vector<std::uint16_t> surface_of_;
  std::vector<std::string> surface_names_;
};

// Quaternion (w, x, y, z) of the rotation whose columns are the given
// right-handed orthonormal axes.
Eigen::Vector4f QuaternionFromAxes(const Eigen::Vector3d& x_axis, const Eigen::Vector3d& y_axis,
                                   const Eigen::Vector3d& z_axis);

}  // namespace ugs
