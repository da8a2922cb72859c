#include "ugs/gradients/rasterizer_backward.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <random>

#include "render_support/finite_difference.h"
#include "render_support/random_scene.h"
#include "ugs/render/rasterizer.h"
#include "ugs/render/splat_math.h"

namespace ugs {
namespace {

using testing::CentralDifference;
using testing::FdResult;
using testing::FdSample;
using testing::RandomScene;
using testing::RandomSceneOptions;
using testing::TestCamera;
using testing::TestPose;

// A scalar loss L = sum of weights times every rendered value (colour, alpha,
// expected depth): smooth in the parameters wherever the forward's discrete
// decisions hold, and it exercises every output's gradient at once. The
// weights are a smooth field, mostly positive, with a ramp (so that a
// Gaussian's growth or shift, or the camera's, adds up over the pixels
// instead of cancelling, keeping the derivative well above the float noise
// of a difference), plus random noise. Pixels can be masked out (weight 0),
// to drop those where a difference crosses a discrete decision.
struct RandomLoss {
  std::vector<float> rgb, alpha, depth;

  RandomLoss(const PinholeCamera& camera, uint64_t seed) {
    std::mt19937_64 rng(seed);
    std::normal_distribution<float> normal(0.f, 1.f);
    for (int y = 0; y < camera.height; ++y) {
      for (int x = 0; x < camera.width; ++x) {
        const float ramp = 1.5f * x / camera.width - 0.8f * y / camera.height;
        for (int c = 0; c < 3; ++c)
          rgb.push_back(1.f + ramp + 0.5f * std::sin(0.35f * x + 0.25f * y + 2.f * c) + 0.3f * normal(rng));
        alpha.push_back(0.5f + 0.5f * std::cos(0.3f * x - 0.2f * y) + 0.3f * normal(rng));
        depth.push_back(0.2f * std::sin(0.2f * x + 0.3f * y) + 0.1f * normal(rng));
      }
    }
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
  // The loss's terms per pixel.
  FdSample Sample(const RenderResult& r, std::vector<uint32_t> structure, double applied_offset) const {
    FdSample sample{std::vector<double>(alpha.size()), std::move(structure), applied_offset};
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

struct Scene {
  GaussianCloud cloud;
  PinholeCamera camera;
  Rigid3d pose;
  RenderOptions options;
};

// The largest power of two <= x.
double PowerOfTwoBelow(double x) { return std::ldexp(1.0, static_cast<int>(std::floor(std::log2(x)))); }

// First steps tried (then halved as needed). For a mean, half the Gaussian's
// effective size (its largest scale, or the 2D dilation's ~0.55 px
// back-projected, whichever is larger): large enough to move the loss well
// above float noise. The other parameters act on dimensionless quantities.
double MeanStep(const Scene& scene, std::size_t i) {
  const Eigen::Vector3d p(scene.cloud.means[3 * i], scene.cloud.means[3 * i + 1], scene.cloud.means[3 * i + 2]);
  const double z = std::max((scene.pose * p).z(), 1e-3);
  const float* s = &scene.cloud.log_scales[3 * i];
  const double size = std::max(std::exp(double{std::max({s[0], s[1], s[2]})}), 0.55 * z / scene.camera.fx);
  return PowerOfTwoBelow(size / 2);
}

struct ParameterKind {
  const char* name;
  std::vector<float> GaussianCloud::*values;
  std::vector<float> GaussianGradients::*gradients;
  double (*step)(const Scene&, std::size_t gaussian);
};
const ParameterKind kKinds[] = {
    {"mean", &GaussianCloud::means, &GaussianGradients::means, MeanStep},
    {"log_scale", &GaussianCloud::log_scales, &GaussianGradients::log_scales,
     [](const Scene&, std::size_t) { return 1.0 / 8; }},
    {"rotation", &GaussianCloud::rotations, &GaussianGradients::rotations,
     [](const Scene& scene, std::size_t i) {
       const float* q = &scene.cloud.rotations[4 * i];
       return PowerOfTwoBelow(std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]) / 8);
     }},
    {"opacity_logit", &GaussianCloud::opacity_logits, &GaussianGradients::opacity_logits,
     [](const Scene&, std::size_t) { return 1.0 / 4; }},
    // Colour is linear in the coefficients (up to its clamp at 0).
    {"sh", &GaussianCloud::sh, &GaussianGradients::sh, [](const Scene&, std::size_t) { return 1.0 / 2; }},
};

struct CheckStats {
  int compared = 0, unstable = 0, negligible = 0;
};

// The kind's typical gradient magnitude: the 90th percentile of the nonzero
// |gradient| (robust to the huge gradients of Gaussians at the near plane).
double TypicalMagnitude(const std::vector<float>& gradient) {
  std::vector<double> magnitudes;
  for (float g : gradient)
    if (g != 0.f) magnitudes.push_back(std::abs(g));
  if (magnitudes.empty()) return 0.0;
  std::sort(magnitudes.begin(), magnitudes.end());
  return magnitudes[magnitudes.size() * 9 / 10];
}

// Checks every parameter of the given kind against central differences of
// the loss (finite_difference.h). Pixels where a step flips a discrete
// decision are dropped from both sides (the analytic side is recomputed with
// their weights zeroed). Steps start large, where float noise is small
// relative to the change of the loss, and are halved until the Richardson
// extrapolations at two levels agree to 5e-4.
//
// A difference of float renders resolves a derivative only as well as the
// renders' rounding allows: a Gaussian that changes a few pixels by a few
// hundred ulps, or whose per-pixel changes cancel, is not resolved to 1e-3.
// Such a gradient (estimated noise above 1/2000 of it) is negligible for this
// test and only checked within the noise; the others must match to 1e-3
// relative. Parameters whose difference agrees at no step are skipped and
// counted; they must stay rare.
CheckStats CheckKind(const ParameterKind& kind, const Scene& scene, const RandomLoss& loss,
                     const GaussianGradients& analytic) {
  const std::vector<float>& gradient = analytic.*kind.gradients;
  const double typical = TypicalMagnitude(gradient);
  CheckStats stats;
  GaussianCloud cloud = scene.cloud;
  std::vector<float>& values = cloud.*kind.values;
  const std::size_t per_gaussian = values.size() / cloud.size();
  testing::FdOptions fd_options;
  fd_options.max_halvings = 10;
  fd_options.agreement = 5e-4;
  fd_options.unstable_pixels = testing::UnstablePixels::kDrop;
  for (std::size_t j = 0; j < values.size(); ++j) {
    fd_options.step = kind.step(scene, j / per_gaussian);
    const float original = values[j];
    const auto evaluate = [&](double offset) {
      values[j] = static_cast<float>(original + offset);
      const double applied = double{values[j]} - original;
      const RenderResult r = Render(cloud, scene.camera, scene.pose, scene.options);
      FdSample sample = loss.Sample(
          r, testing::DecisionStructure(r, cloud, scene.camera, scene.pose, scene.options, {j / per_gaussian}),
          applied);
      values[j] = original;
      return sample;
    };
    const FdResult fd = CentralDifference(evaluate, SumStable, fd_options);
    const double noise = testing::Norm(fd.noise);
    if (!fd.valid) {
      if (std::abs(gradient[j]) > 1000 * noise) ++stats.unstable;
      continue;
    }
    double a = gradient[j];
    if (std::find(fd.stable.begin(), fd.stable.end(), 0) != fd.stable.end()) {
      const RandomLoss masked = loss.Masked(fd.stable);
      a = (RenderBackward(scene.cloud, scene.camera, scene.pose, scene.options, masked.Gradients()).gaussians.*
           kind.gradients)[j];
    }
    const double f = fd.checked[0];
    if (std::abs(f) <= 1000 * noise) {
      ++stats.negligible;
      EXPECT_NEAR(a, f, 10 * noise + 1e-4 * typical)
          << kind.name << "[" << j << "] (Gaussian " << j / per_gaussian << ")";
      continue;
    }
    ++stats.compared;
    const double relative = std::abs(a - f) / std::max(std::abs(a), std::abs(f));
    EXPECT_LE(relative, 1e-3) << kind.name << "[" << j << "] (Gaussian " << j / per_gaussian << "): analytic " << a
                              << ", finite difference " << f << ", step " << fd.step << ", noise " << noise;
  }
  return stats;
}

// (SH degree, scale offset added to every log-scale).
class BackwardVsFiniteDifferences : public ::testing::TestWithParam<std::tuple<int, float>> {};

// Random scenes (random_scene.h): Gaussians from sub-pixel to larger than a
// tile, straddling tiles and the image border, nearly transparent (o ~ 0.007)
// to capped (o > 0.99), a few hugging the near plane (their tx/tz clamp is
// active), every parameter kind, SH degree 0..3, non-black background; and
// the same scenes with Gaussians 4.5x larger, whose shape parameters the
// differences resolve better.
TEST_P(BackwardVsFiniteDifferences, EveryParameterKind) {
  const auto [sh_degree, log_scale_offset] = GetParam();
  RandomSceneOptions scene_options;
  scene_options.num_gaussians = 60;
  scene_options.sh_degree = sh_degree;
  scene_options.seed = 100 + sh_degree;
  Scene scene{RandomScene(scene_options), TestCamera(45, 34), TestPose(), {}};
  for (float& s : scene.cloud.log_scales) s += log_scale_offset;
  scene.options.background[0] = 0.3f;
  scene.options.background[2] = 0.8f;
  const RandomLoss loss(scene.camera, 7 + sh_degree);
  const RenderBackwardResult analytic =
      RenderBackward(scene.cloud, scene.camera, scene.pose, scene.options, loss.Gradients());
  for (const ParameterKind& kind : kKinds) {
    const CheckStats stats = CheckKind(kind, scene, loss, analytic.gaussians);
    EXPECT_GE(stats.compared, 3) << kind.name;
    EXPECT_LE(stats.unstable, std::max(2, stats.compared / 20)) << kind.name;
  }
}

INSTANTIATE_TEST_SUITE_P(ShDegreesAndSizes, BackwardVsFiniteDifferences,
                         ::testing::Combine(::testing::Values(0, 1, 2, 3), ::testing::Values(0.0f, 1.5f)));

// Exp(offset e_component) * pose, with the rotation's exponential and the
// translation as is (SE(3)'s V(omega) factor changes nothing to first order).
Rigid3d Perturbed(const Rigid3d& pose, int component, double offset) {
  Eigen::Matrix<double, 6, 1> delta = Eigen::Matrix<double, 6, 1>::Zero();
  delta[component] = offset;
  const Eigen::Vector3d omega = delta.head<3>();
  const Eigen::Quaterniond q = omega.norm() > 0
                                   ? Eigen::Quaterniond(Eigen::AngleAxisd(omega.norm(), omega.normalized()))
                                   : Eigen::Quaterniond::Identity();
  return Rigid3d(q, delta.tail<3>()) * pose;
}

// A moving camera moves every Gaussian at once, so every pixel's float
// rounding changes: the loss's noise is that of the whole image, and the
// scene is kept to a few Gaussians of a few pixels to tens of pixels, away
// from the near plane. Components the difference cannot resolve to 1e-3
// (estimated noise above 1/1000 of the value) are checked within the noise;
// the rigid-motion test below checks every component exactly.
GaussianCloud PoseScene(int sh_degree, uint64_t seed) {
  RandomSceneOptions scene_options;
  scene_options.num_gaussians = 40;
  scene_options.sh_degree = sh_degree;
  scene_options.seed = seed;
  const GaussianCloud random = RandomScene(scene_options);
  GaussianCloud cloud;
  cloud.sh_degree = sh_degree;
  const int k = cloud.num_sh_coefficients();
  for (std::size_t i = 0; i < random.size(); ++i) {
    const Eigen::Vector3d p(random.means[3 * i], random.means[3 * i + 1], random.means[3 * i + 2]);
    if ((TestPose() * p).z() < 0.3) continue;
    cloud.means.insert(cloud.means.end(), &random.means[3 * i], &random.means[3 * i + 3]);
    for (int c = 0; c < 3; ++c) cloud.log_scales.push_back(random.log_scales[3 * i + c] + 1.0f);
    cloud.rotations.insert(cloud.rotations.end(), &random.rotations[4 * i], &random.rotations[4 * i + 4]);
    cloud.opacity_logits.push_back(std::clamp(random.opacity_logits[i], -1.5f, 2.0f));
    cloud.sh.insert(cloud.sh.end(), &random.sh[i * k * 3], &random.sh[(i + 1) * k * 3]);
  }
  return cloud;
}

TEST(RasterizerBackward, PoseGradientMatchesFiniteDifferences) {
  int resolved = 0;
  for (int sh_degree : {0, 3}) {
    Scene scene{PoseScene(sh_degree, 200 + sh_degree), TestCamera(45, 34), TestPose(), {}};
    scene.options.background[1] = 0.5f;
    const RandomLoss loss(scene.camera, 11 + sh_degree);
    testing::FdOptions fd_options;
    fd_options.step = 1.0 / 64;
    fd_options.max_halvings = 10;
    fd_options.agreement = 5e-4;
    fd_options.unstable_pixels = testing::UnstablePixels::kDrop;
    for (int k = 0; k < 6; ++k) {
      const auto evaluate = [&](double offset) {
        const Rigid3d pose = Perturbed(scene.pose, k, offset);
        const RenderResult r = Render(scene.cloud, scene.camera, pose, scene.options);
        return loss.Sample(r, testing::DecisionStructure(r, scene.cloud, scene.camera, pose, scene.options), offset);
      };
      const FdResult fd = CentralDifference(evaluate, SumStable, fd_options);
      if (!fd.valid) continue;
      const RandomLoss masked = loss.Masked(fd.stable);
      const double a =
          RenderBackward(scene.cloud, scene.camera, scene.pose, scene.options, masked.Gradients()).cam_from_world[k];
      const double f = fd.checked[0], noise = testing::Norm(fd.noise);
      resolved += std::abs(f) > 1000 * noise;
      EXPECT_NEAR(a, f, std::max(1e-3 * std::abs(f), 10 * noise)) << "SH " << sh_degree << ", component " << k;
    }
  }
  EXPECT_GE(resolved, 9);
}

// Moving the camera by Exp(delta) renders what moving every Gaussian by
// A = cam^-1 Exp(delta) cam renders, with the same discrete decisions: to
// first order each mean moves by R^T (omega x p_cam + v) and each rotation
// by the quaternion (1, R^T omega / 2) on the left. So the pose gradient
// is the Gaussians' mean and rotation gradients contracted with that motion,
// exactly. The view direction of the SH moves with the camera centre alike
// for v; for omega the camera's motion also turns the SH frame, so omega is
// compared at SH degree 0.
TEST(RasterizerBackward, PoseGradientEqualsTheSceneMovingTheOtherWay) {
  for (int sh_degree : {0, 2}) {
    RandomSceneOptions scene_options;
    scene_options.sh_degree = sh_degree;
    scene_options.seed = 300 + sh_degree;
    scene_options.near_plane = 0.3;  // the closest Gaussians at 0.15..0.45, not dominating the sums
    const GaussianCloud cloud = RandomScene(scene_options);
    const PinholeCamera camera = TestCamera();
    const Rigid3d pose = TestPose();
    const RandomLoss loss(camera, 5);
    const RenderBackwardResult analytic = RenderBackward(cloud, camera, pose, {}, loss.Gradients());
    const Eigen::Matrix3d r = pose.rotation.toRotationMatrix();
    Eigen::Vector3d omega = Eigen::Vector3d::Zero(), v = Eigen::Vector3d::Zero();
    double magnitude = 0;  // sum of the terms' sizes, for the tolerance
    for (std::size_t i = 0; i < cloud.size(); ++i) {
      const Eigen::Vector3d p(cloud.means[3 * i], cloud.means[3 * i + 1], cloud.means[3 * i + 2]);
      const Eigen::Vector3d d_mean = r * Eigen::Vector3d(analytic.gaussians.means[3 * i],
                                                         analytic.gaussians.means[3 * i + 1],
                                                         analytic.gaussians.means[3 * i + 2]);
      const float* q = &cloud.rotations[4 * i];
      const float* dq = &analytic.gaussians.rotations[4 * i];
      const Eigen::Vector3d q_v(q[1], q[2], q[3]), dq_v(dq[1], dq[2], dq[3]);
      // dL = dq . ((0, w) (x) q) / 2 = w . (q_w dq_v - dq_w q_v + q_v x dq_v) / 2, with w = R^T omega.
      const Eigen::Vector3d d_rotation = 0.5 * r * (double{q[0]} * dq_v - double{dq[0]} * q_v + q_v.cross(dq_v));
      v += d_mean;
      omega += (pose * p).cross(d_mean) + d_rotation;
      magnitude += d_mean.norm() * (1 + (pose * p).norm()) + d_rotation.norm();
    }
    for (int k = 0; k < 3; ++k) {
      EXPECT_NEAR(analytic.cam_from_world[3 + k], v[k], 1e-5 * std::abs(v[k]) + 1e-6 * magnitude)
          << "SH " << sh_degree << ", v " << k;
      if (sh_degree == 0) {
        EXPECT_NEAR(analytic.cam_from_world[k], omega[k], 1e-5 * std::abs(omega[k]) + 1e-6 * magnitude)
            << "omega " << k;
      }
    }
  }
}

// One opaque Gaussian: where o exp(power) > 0.99 alpha is the constant 0.99,
// so a loss on those pixels' alpha has no gradient to opacity, size or
// position; on the pixels below the cap it has.
TEST(RasterizerBackward, CappedAlphaHasNoGradient) {
  GaussianCloud cloud;
  cloud.resize(1);
  cloud.means = {0.f, 0.f, 2.f};
  cloud.log_scales.assign(3, std::log(0.5f));  // sigma ~ 7 px
  cloud.rotations = {1.f, 0.f, 0.f, 0.f};
  cloud.opacity_logits[0] = 8.f;  // o = 0.99966: capped within ~1 px of the centre
  PinholeCamera camera = TestCamera(48, 48);
  camera.cx = camera.cy = 23.5;
  const RenderResult render = Render(cloud, camera, Rigid3d());
  std::vector<float> capped(render.alpha.size()), uncapped(render.alpha.size());
  int num_capped = 0;
  for (std::size_t p = 0; p < render.alpha.size(); ++p) {
    // alpha = 1 - (1 - 0.99) in float; the band just below the cap is left out.
    if (render.alpha[p] > kMaxAlpha - 1e-6f) {
      capped[p] = 1.f;
      ++num_capped;
    } else if (render.alpha[p] < 0.98f) {
      uncapped[p] = 1.f;
    }
  }
  ASSERT_GT(num_capped, 4);
  const RenderBackwardResult on_capped = RenderBackward(cloud, camera, Rigid3d(), {}, {{}, capped, {}});
  EXPECT_EQ(on_capped.gaussians.opacity_logits[0], 0.f);
  for (float g : on_capped.gaussians.log_scales) EXPECT_EQ(g, 0.f);
  for (float g : on_capped.gaussians.means) EXPECT_EQ(g, 0.f);
  const RenderBackwardResult on_uncapped = RenderBackward(cloud, camera, Rigid3d(), {}, {{}, uncapped, {}});
  EXPECT_GT(on_uncapped.gaussians.opacity_logits[0], 0.f);
  EXPECT_GT(on_uncapped.gaussians.log_scales[0], 0.f);
}

TEST(RasterizerBackward, IdenticalBytesForOneAndTwoThreads) {
  RandomSceneOptions scene_options;
  scene_options.num_gaussians = 20000;
  scene_options.sh_degree = 2;
  const GaussianCloud cloud = RandomScene(scene_options);
  const PinholeCamera camera = TestCamera(320, 240);
  const RandomLoss loss(camera, 3);
  RenderOptions options;
  options.num_threads = 1;
  const RenderBackwardResult one = RenderBackward(cloud, camera, TestPose(), options, loss.Gradients());
  options.num_threads = 2;
  const RenderBackwardResult two = RenderBackward(cloud, camera, TestPose(), options, loss.Gradients());
  const auto same_bytes = [](const std::vector<float>& a, const std::vector<float>& b) {
    return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0;
  };
  EXPECT_TRUE(same_bytes(one.gaussians.means, two.gaussians.means));
  EXPECT_TRUE(same_bytes(one.gaussians.log_scales, two.gaussians.log_scales));
  EXPECT_TRUE(same_bytes(one.gaussians.rotations, two.gaussians.rotations));
  EXPECT_TRUE(same_bytes(one.gaussians.opacity_logits, two.gaussians.opacity_logits));
  EXPECT_TRUE(same_bytes(one.gaussians.sh, two.gaussians.sh));
  EXPECT_EQ(std::memcmp(one.cam_from_world.data(), two.cam_from_world.data(), sizeof(double) * 6), 0);
}

TEST(RasterizerBackward, EmptyGradientsMeanZero) {
  const GaussianCloud cloud = RandomScene({});
  const PinholeCamera camera = TestCamera();
  const std::size_t pixels = static_cast<std::size_t>(camera.width) * camera.height;
  const std::vector<float> zeros(3 * pixels, 0.f), ones(pixels, 1.f);
  const RenderBackwardResult empty = RenderBackward(cloud, camera, TestPose(), {}, {{}, ones, {}});
  const RenderBackwardResult explicit_zeros =
      RenderBackward(cloud, camera, TestPose(), {}, {zeros, ones, std::span(zeros).first(pixels)});
  EXPECT_EQ(empty.gaussians.means, explicit_zeros.gaussians.means);
  EXPECT_EQ(empty.gaussians.sh, explicit_zeros.gaussians.sh);
  EXPECT_EQ(empty.cam_from_world, explicit_zeros.cam_from_world);
  const RenderBackwardResult none = RenderBackward(cloud, camera, TestPose(), {}, {});
  for (float g : none.gaussians.means) ASSERT_EQ(g, 0.f);
  EXPECT_TRUE(none.cam_from_world.isZero());
}

// The training step's fused pair: the replayed render is the forward's
// image (same decisions; colour sums within float rounding), and the backward
// of that render is exactly Backward's, 2D mean gradients and flags included.
TEST(RasterizerBackward, RenderForBackwardMatchesRenderAndBackward) {
  RandomSceneOptions scene_options;
  scene_options.num_gaussians = 3000;
  const GaussianCloud cloud = RandomScene(scene_options);
  const PinholeCamera camera = TestCamera(200, 150);
  const RandomLoss loss(camera, 5);
  RenderOptions options;
  options.background[1] = 0.25f;
  const RenderResult forward = Render(cloud, camera, TestPose(), options);
  BackwardRenderer renderer;
  std::vector<float> rgb;
  renderer.RenderForBackward(cloud, camera, TestPose(), options, &rgb);
  ASSERT_EQ(rgb.size(), forward.rgb.size());
  float worst = 0;
  for (std::size_t e = 0; e < rgb.size(); ++e) worst = std::max(worst, std::abs(rgb[e] - forward.rgb[e]));
  EXPECT_LT(worst, 1e-5f);
  RenderBackwardResult fused;
  renderer.BackwardOfLastRender(loss.Gradients(), &fused);
  const RenderBackwardResult plain = RenderBackward(cloud, camera, TestPose(), options, loss.Gradients());
  EXPECT_EQ(fused.gaussians.means, plain.gaussians.means);
  EXPECT_EQ(fused.gaussians.log_scales, plain.gaussians.log_scales);
  EXPECT_EQ(fused.gaussians.opacity_logits, plain.gaussians.opacity_logits);
  EXPECT_EQ(fused.gaussians.sh, plain.gaussians.sh);
  EXPECT_EQ(fused.means2d, plain.means2d);
  EXPECT_EQ(fused.rendered, plain.rendered);
  EXPECT_EQ(fused.cam_from_world, plain.cam_from_world);
  // Each render serves one backward.
  EXPECT_THROW(renderer.BackwardOfLastRender(loss.Gradients(), &fused), std::invalid_argument);
}

// The 2D mean gradient is d L / d (u, v): shifting every Gaussian's projected
// mean by a pixel step equals moving the camera's principal point.
TEST(RasterizerBackward, Means2dIsTheGradientOfTheProjectedMean) {
  RandomSceneOptions scene_options;
  scene_options.num_gaussians = 400;
  const GaussianCloud cloud = RandomScene(scene_options);
  PinholeCamera camera = TestCamera(160, 120);
  const RandomLoss loss(camera, 9);
  const RenderBackwardResult result = RenderBackward(cloud, camera, TestPose(), {}, loss.Gradients());
  double du = 0, dv = 0;
  std::size_t rendered = 0;
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    du += result.means2d[2 * i];
    dv += result.means2d[2 * i + 1];
    rendered += result.rendered[i];
    if (!result.rendered[i]) EXPECT_EQ(result.means2d[2 * i], 0.f);
  }
  EXPECT_GT(rendered, 100u);
  // u = fx x / z + cx: d L / d cx = sum_i d L / d u_i (footprints move with the mean).
  const auto loss_at = [&](double cx, double cy) {
    PinholeCamera c = camera;
    c.cx = cx;
    c.cy = cy;
    double sum = 0;
    for (double v : loss.Sample(Render(cloud, c, TestPose(), {}), {}, 0).values) sum += v;
    return sum;
  };
  const double h = 0.05;
  const double fd_u = (loss_at(camera.cx + h, camera.cy) - loss_at(camera.cx - h, camera.cy)) / (2 * h);
  const double fd_v = (loss_at(camera.cx, camera.cy + h) - loss_at(camera.cx, camera.cy - h)) / (2 * h);
  // Measured 0.40 % (u) and 0.36 % (v) apart: the 1/255 skip makes the
  // finite difference step over a few pixels' thresholds. 1.5 %: ~4x that.
  EXPECT_NEAR(du, fd_u, 0.015 * std::abs(fd_u));
  EXPECT_NEAR(dv, fd_v, 0.015 * std::abs(fd_v));
}

TEST(RasterizerBackward, RejectsInvalidInput) {
  const GaussianCloud cloud = RandomScene({});
  const PinholeCamera camera = TestCamera();
  const std::vector<float> short_buffer(10, 0.f);
  EXPECT_THROW(RenderBackward(cloud, camera, TestPose(), {}, {short_buffer, {}, {}}), std::invalid_argument);
  EXPECT_THROW(RenderBackward(cloud, camera, TestPose(), {}, {{}, short_buffer, {}}), std::invalid_argument);
  EXPECT_THROW(RenderBackward(cloud, camera, TestPose(), {}, {{}, {}, short_buffer}), std::invalid_argument);
  RenderOptions options;
  options.sh_degree = 9;
  EXPECT_THROW(RenderBackward(cloud, camera, TestPose(), options, {}), std::invalid_argument);
  GaussianCloud broken = cloud;
  broken.rotations.pop_back();
  EXPECT_THROW(RenderBackward(broken, camera, TestPose(), {}, {}), std::invalid_argument);
}

}  // namespace
}  // namespace ugs
