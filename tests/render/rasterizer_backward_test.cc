#include "ugs/render/rasterizer_backward.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <random>
#include <string>

#include "render/finite_difference.h"
#include "render/random_scene.h"
#include "ugs/render/rasterizer.h"

namespace ugs {
namespace {

using testing::CentralDifference;
using testing::FdResult;
using testing::FdSample;
using testing::RandomScene;
using testing::RandomSceneOptions;
using testing::TestCamera;
using testing::TestPose;

// A scalar loss L = sum of random weights times every rendered value (colour,
// alpha, expected depth): smooth in the parameters wherever the forward's
// discrete decisions hold, and it exercises every output's gradient at once.
// Pixels can be masked out (weight 0), to drop those where a finite
// difference crosses a discrete decision.
struct RandomLoss {
  std::vector<float> rgb, alpha, depth;

  RandomLoss(const PinholeCamera& camera, uint64_t seed) {
    std::mt19937_64 rng(seed);
    std::normal_distribution<float> normal(0.f, 1.f);
    const std::size_t pixels = static_cast<std::size_t>(camera.width) * camera.height;
    for (std::size_t p = 0; p < 3 * pixels; ++p) rgb.push_back(normal(rng));
    for (std::size_t p = 0; p < pixels; ++p) alpha.push_back(normal(rng));
    for (std::size_t p = 0; p < pixels; ++p) depth.push_back(0.3f * normal(rng));
  }
  RenderOutputGradients Gradients() const { return {rgb, alpha, depth}; }
  RandomLoss Masked(const std::vector<uint8_t>& keep) const {
    RandomLoss masked = *this;
    for (std::size_t p = 0; p < keep.size(); ++p) {
      if (keep[p]) continue;
      for (int c = 0; c < 3; ++c) masked.rgb[3 * p + c] = 0.f;
      masked.alpha[p] = masked.depth[p] = 0.f;
    }
    return masked;
  }
  // The loss's terms per pixel, and the pixels' structure.
  FdSample Sample(const RenderResult& r, double applied_offset) const {
    FdSample sample{std::vector<double>(alpha.size()), r.n_contrib, applied_offset};
    for (std::size_t p = 0; p < alpha.size(); ++p)
      sample.values[p] = double{rgb[3 * p]} * r.rgb[3 * p] + double{rgb[3 * p + 1]} * r.rgb[3 * p + 1] +
                         double{rgb[3 * p + 2]} * r.rgb[3 * p + 2] + double{alpha[p]} * r.alpha[p] +
                         double{depth[p]} * r.depth[p];
    return sample;
  }
};

// The loss over the stable pixels.
std::vector<double> SumStable(const std::vector<double>& derivative, const std::vector<uint8_t>&) {
  double sum = 0;
  for (double d : derivative) sum += d;  // unstable pixels are 0
  return {sum};
}

struct ParameterKind {
  const char* name;
  std::vector<float> GaussianCloud::*values;
  std::vector<float> GaussianGradients::*gradients;
};
const ParameterKind kKinds[] = {
    {"mean", &GaussianCloud::means, &GaussianGradients::means},
    {"log_scale", &GaussianCloud::log_scales, &GaussianGradients::log_scales},
    {"rotation", &GaussianCloud::rotations, &GaussianGradients::rotations},
    {"opacity_logit", &GaussianCloud::opacity_logits, &GaussianGradients::opacity_logits},
    {"sh", &GaussianCloud::sh, &GaussianGradients::sh},
};

struct CheckStats {
  int compared = 0, unstable = 0, negligible = 0, masked = 0;
  double worst = 0;
};

struct Scene {
  GaussianCloud cloud;
  PinholeCamera camera;
  Rigid3d pose;
  RenderOptions options;
};

// Checks every parameter of the given kind against central differences of
// the loss. Pixels where a step flips a discrete decision are dropped from
// both sides (the analytic side is recomputed with their weights zeroed). A
// parameter is compared where its gradient is not negligible (above 1e-3 of
// the largest of its kind: below that, float noise dominates the difference);
// those whose difference is unstable between step sizes at every step are
// counted and skipped, and must stay rare.
CheckStats CheckKind(const ParameterKind& kind, const Scene& scene, const RandomLoss& loss,
                     const GaussianGradients& analytic) {
  const std::vector<float>& gradient = analytic.*kind.gradients;
  float scale = 0.f;
  for (float g : gradient) scale = std::max(scale, std::abs(g));
  CheckStats stats;
  GaussianCloud cloud = scene.cloud;
  std::vector<float>& values = cloud.*kind.values;
  const std::size_t per_gaussian = values.size() / cloud.size();
  testing::FdOptions fd_options;
  fd_options.step = 1.0 / 256;
  fd_options.absolute_floor = 1e-5 * scale;
  fd_options.allow_unstable_pixels = true;
  for (std::size_t j = 0; j < values.size(); ++j) {
    const float original = values[j];
    const auto evaluate = [&](double offset) {
      values[j] = static_cast<float>(original + offset);
      const double applied = double{values[j]} - original;
      const RenderResult r = Render(cloud, scene.camera, scene.pose, scene.options);
      values[j] = original;
      return loss.Sample(r, applied);
    };
    const FdResult fd = CentralDifference(evaluate, SumStable, fd_options);
    if (!fd.valid) {
      ++stats.unstable;
      continue;
    }
    double a = gradient[j];
    if (std::find(fd.stable.begin(), fd.stable.end(), 0) != fd.stable.end()) {
      ++stats.masked;
      const RandomLoss masked = loss.Masked(fd.stable);
      a = (RenderBackward(scene.cloud, scene.camera, scene.pose, scene.options, masked.Gradients()).gaussians.*
           kind.gradients)[j];
    }
    const double f = fd.checked[0];
    if (std::max(std::abs(a), std::abs(f)) <= 1e-3 * scale) {
      ++stats.negligible;
      EXPECT_NEAR(a, f, 1e-3 * scale) << kind.name << " " << j;
      continue;
    }
    ++stats.compared;
    const double relative = std::abs(a - f) / std::max(std::abs(a), std::abs(f));
    stats.worst = std::max(stats.worst, relative);
    EXPECT_LE(relative, 1e-3) << kind.name << "[" << j << "] (Gaussian " << j / per_gaussian
                              << "): analytic " << a << ", finite difference " << f << ", step " << fd.step;
  }
  return stats;
}

class BackwardVsFiniteDifferences : public ::testing::TestWithParam<int> {};

// Random scenes (random_scene.h): Gaussians from sub-pixel to larger than a
// tile, straddling tiles and the image border, nearly transparent (o ~ 0.007)
// to capped (o > 0.99), a few hugging the near plane (their tx/tz clamp is
// active), every parameter kind, SH degree 0..3, non-black background.
TEST_P(BackwardVsFiniteDifferences, EveryParameterKind) {
  const int sh_degree = GetParam();
  RandomSceneOptions scene_options;
  scene_options.num_gaussians = 60;
  scene_options.sh_degree = sh_degree;
  scene_options.seed = 100 + sh_degree;
  Scene scene{RandomScene(scene_options), TestCamera(45, 34), TestPose(), {}};
  scene.options.background[0] = 0.3f;
  scene.options.background[2] = 0.8f;
  const RandomLoss loss(scene.camera, 7 + sh_degree);
  const RenderBackwardResult analytic =
      RenderBackward(scene.cloud, scene.camera, scene.pose, scene.options, loss.Gradients());
  for (const ParameterKind& kind : kKinds) {
    const CheckStats stats = CheckKind(kind, scene, loss, analytic.gaussians);
    std::printf("sh %d %-14s compared %4d unstable %3d negligible %4d masked %4d worst %.2e\n", sh_degree, kind.name,
                stats.compared, stats.unstable, stats.negligible, stats.masked, stats.worst);
    EXPECT_GT(stats.compared, 0) << kind.name;
    EXPECT_LE(stats.unstable, std::max(2, stats.compared / 10)) << kind.name;
  }
}

INSTANTIATE_TEST_SUITE_P(ShDegrees, BackwardVsFiniteDifferences, ::testing::Values(0, 1, 2, 3));

Rigid3d Perturbed(const Rigid3d& pose, int component, double offset) {
  Eigen::Matrix<double, 6, 1> delta = Eigen::Matrix<double, 6, 1>::Zero();
  delta[component] = offset;
  const Eigen::Vector3d omega = delta.head<3>();
  const Eigen::Quaterniond q = omega.norm() > 0 ? Eigen::Quaterniond(Eigen::AngleAxisd(omega.norm(), omega.normalized()))
                                                : Eigen::Quaterniond::Identity();
  return Rigid3d(q, delta.tail<3>()) * pose;
}

TEST(RasterizerBackward, PoseGradientMatchesFiniteDifferences) {
  for (int sh_degree : {0, 3}) {
    RandomSceneOptions scene_options;
    scene_options.num_gaussians = 60;
    scene_options.sh_degree = sh_degree;
    scene_options.seed = 200 + sh_degree;
    Scene scene{RandomScene(scene_options), TestCamera(45, 34), TestPose(), {}};
    scene.options.background[1] = 0.5f;
    const RandomLoss loss(scene.camera, 11 + sh_degree);
    const RenderBackwardResult analytic =
        RenderBackward(scene.cloud, scene.camera, scene.pose, scene.options, loss.Gradients());
    testing::FdOptions fd_options;
    fd_options.step = 1.0 / 1024;
    fd_options.allow_unstable_pixels = true;
    for (int k = 0; k < 6; ++k) {
      const auto evaluate = [&](double offset) {
        return loss.Sample(Render(scene.cloud, scene.camera, Perturbed(scene.pose, k, offset), scene.options), offset);
      };
      const FdResult fd = CentralDifference(evaluate, SumStable, fd_options);
      ASSERT_TRUE(fd.valid) << "component " << k;
      const RandomLoss masked = loss.Masked(fd.stable);
      const double a =
          RenderBackward(scene.cloud, scene.camera, scene.pose, scene.options, masked.Gradients()).cam_from_world[k];
      const int dropped = static_cast<int>(std::count(fd.stable.begin(), fd.stable.end(), 0));
      std::printf("pose sh %d k %d step %g dropped %d analytic %.8g (full %.8g) fd %.8g\n", sh_degree, k, fd.step,
                  dropped, a, analytic.cam_from_world[k], fd.checked[0]);
      EXPECT_NEAR(a, fd.checked[0], 1e-3 * std::abs(fd.checked[0])) << "component " << k;
    }
  }
}

}  // namespace
}  // namespace ugs
