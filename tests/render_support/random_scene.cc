#include "render_support/random_scene.h"

#include <cmath>
#include <random>

namespace ugs::testing {

PinholeCamera TestCamera(int width, int height) {
  PinholeCamera camera;
  camera.width = width;
  camera.height = height;
  camera.fx = 0.9 * width;
  camera.fy = 0.95 * width;
  camera.cx = 0.5 * width - 0.3;  // off-centre on purpose
  camera.cy = 0.5 * height + 0.7;
  return camera;
}

Rigid3d TestPose() {
  const Eigen::Quaterniond q(Eigen::AngleAxisd(0.3, Eigen::Vector3d(0.2, 1.0, -0.4).normalized()));
  return Rigid3d(q, Eigen::Vector3d(0.1, -0.2, 0.5));
}

GaussianCloud RandomScene(const RandomSceneOptions& options) {
  std::mt19937_64 rng(options.seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::normal_distribution<double> normal(0.0, 1.0);
  const PinholeCamera camera = TestCamera();
  const Rigid3d world_from_cam = TestPose().Inverse();

  GaussianCloud cloud;
  cloud.sh_degree = options.sh_degree;
  cloud.resize(options.num_gaussians);
  const int k = cloud.num_sh_coefficients();
  for (std::size_t i = 0; i < options.num_gaussians; ++i) {
    // Depth: mostly 0.5..4, a few hugging the near plane.
    const double z = unit(rng) < 0.05 ? options.near_plane * (0.5 + unit(rng)) : 0.5 + 3.5 * unit(rng);
    // Pixel position spread beyond the image so some straddle the border.
    const double u = (unit(rng) * 1.3 - 0.15) * camera.width;
    const double v = (unit(rng) * 1.3 - 0.15) * camera.height;
    const Eigen::Vector3d p_cam((u - camera.cx) / camera.fx * z, (v - camera.cy) / camera.fy * z, z);
    const Eigen::Vector3d p_world = world_from_cam * p_cam;
    for (int c = 0; c < 3; ++c) cloud.means[3 * i + c] = static_cast<float>(p_world[c]);
    // Log-scales: pixel footprints from ~0.3 px to ~25 px at depth 1.
    const double base = std::log(0.002 + 0.03 * unit(rng) * unit(rng));
    for (int c = 0; c < 3; ++c) cloud.log_scales[3 * i + c] = static_cast<float>(base + 0.8 * normal(rng));
    for (int c = 0; c < 4; ++c) cloud.rotations[4 * i + c] = static_cast<float>(normal(rng));
    // Opacities from nearly transparent to nearly opaque.
    cloud.opacity_logits[i] = static_cast<float>(-5.0 + 10.0 * unit(rng));
    for (int j = 0; j < k * 3; ++j)
      cloud.sh[i * k * 3 + j] = static_cast<float>(j < 3 ? 1.5 * normal(rng) : 0.3 * normal(rng));
  }
  return cloud;
}

}  // namespace ugs::testing
