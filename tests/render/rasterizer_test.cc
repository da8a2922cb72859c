#include "ugs/render/rasterizer.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

#include "render_support/float_mirror_renderer.h"
#include "render_support/random_scene.h"
#include "render_support/reference_renderer.h"

namespace ugs {
namespace {

using testing::RandomScene;
using testing::RandomSceneOptions;
using testing::TestCamera;
using testing::TestPose;

// Largest |fast - reference| over the pixels the reference does not mark
// ambiguous, `per_pixel` values per pixel.
float MaxAbsDiff(const std::vector<float>& a, const std::vector<float>& b, const std::vector<uint8_t>& ambiguous,
                 int per_pixel) {
  EXPECT_EQ(a.size(), b.size());
  float worst = 0.f;
  for (std::size_t i = 0; i < a.size() && i < b.size(); ++i)
    if (!ambiguous[i / per_pixel]) worst = std::max(worst, std::abs(a[i] - b[i]));
  return worst;
}

// The fast path against the independent double-precision reference. The
// values differ by the float path's rounding; measured over every scene of
// this file at most: rgb 8.7e-6, alpha 7.4e-6, depth 2.9e-5 (a ratio over a
// small weight sum), median depth 2.4e-7, extra channels (values to 2.1)
// 1.4e-5; the tolerances are 3-4x those. Ambiguous pixels (a decision within
// float rounding of its threshold) measured at most 0.26 % of a random
// frame, hence max_ambiguous 1 % by default.
void ExpectMatchesReference(const GaussianCloud& cloud, const PinholeCamera& camera, const Rigid3d& pose,
                            const RenderOptions& options, const ExtraChannels& extra = {},
                            double max_ambiguous = 0.01) {
  RenderSummary summary;
  const RenderResult fast = Render(cloud, camera, pose, options, extra, &summary);
  const testing::ReferenceImage reference = testing::ReferenceRenderWithMargins(cloud, camera, pose, options, extra);
  const RenderResult& ref = reference.result;
  const std::vector<uint8_t>& ambiguous = reference.ambiguous;
  ASSERT_GT(summary.num_visible, 0u);
  const std::size_t pixels = fast.alpha.size();
  EXPECT_LE(reference.num_ambiguous, max_ambiguous * pixels);
  EXPECT_LE(MaxAbsDiff(fast.rgb, ref.rgb, ambiguous, 3), 3e-5f);
  EXPECT_LE(MaxAbsDiff(fast.alpha, ref.alpha, ambiguous, 1), 3e-5f);
  EXPECT_LE(MaxAbsDiff(fast.depth, ref.depth, ambiguous, 1), 1e-4f);
  EXPECT_LE(MaxAbsDiff(fast.depth_median, ref.depth_median, ambiguous, 1), 1e-6f);
  if (extra.count > 0) {
    EXPECT_LE(MaxAbsDiff(fast.extra, ref.extra, ambiguous, extra.count), 5e-5f);
  }
  std::size_t contributors_differ = 0;
  for (std::size_t p = 0; p < pixels; ++p) contributors_differ += !ambiguous[p] && fast.n_contrib[p] != ref.n_contrib[p];
  EXPECT_EQ(contributors_differ, 0u);
}

// The fast path against the float mirror of its own arithmetic without
// tiles or alpha box: every value and count must agree (to the bit in
// practice).
void ExpectMatchesFloatMirror(const GaussianCloud& cloud, const PinholeCamera& camera, const Rigid3d& pose,
                              const RenderOptions& options) {
  const RenderResult fast = Render(cloud, camera, pose, options);
  const RenderResult mirror = testing::FloatMirrorRender(cloud, camera, pose, options);
  const std::vector<uint8_t> none(fast.alpha.size(), 0);
  EXPECT_LE(MaxAbsDiff(fast.rgb, mirror.rgb, none, 3), 1e-5f);
  EXPECT_LE(MaxAbsDiff(fast.alpha, mirror.alpha, none, 1), 1e-5f);
  EXPECT_EQ(fast.n_contrib, mirror.n_contrib);
}

class RasterizerVsReference : public ::testing::TestWithParam<int> {};

TEST_P(RasterizerVsReference, MatchesOnRandomScenes) {
  const int sh_degree = GetParam();
  for (uint64_t seed = 1; seed <= 3; ++seed) {
    RandomSceneOptions scene_options;
    scene_options.sh_degree = sh_degree;
    scene_options.seed = seed * 10 + sh_degree;
    const GaussianCloud cloud = RandomScene(scene_options);
    RenderOptions options;
    options.background[0] = 0.2f;
    options.background[2] = 1.0f;
    ExpectMatchesReference(cloud, TestCamera(), TestPose(), options);
    // The map's degree truncated by the option: the dropped bands must not
    // be read.
    options.sh_degree = sh_degree - 1;
    if (sh_degree > 0) ExpectMatchesReference(cloud, TestCamera(), TestPose(), options);
  }
}

INSTANTIATE_TEST_SUITE_P(ShDegrees, RasterizerVsReference, ::testing::Values(0, 1, 2, 3));

TEST(Rasterizer, MatchesReferenceWithExtraChannelsAndOptions) {
  RandomSceneOptions scene_options;
  scene_options.num_gaussians = 600;
  scene_options.seed = 99;
  const GaussianCloud cloud = RandomScene(scene_options);
  std::vector<float> values(cloud.size() * 3);
  for (std::size_t i = 0; i < values.size(); ++i) values[i] = std::sin(0.37f * i) + 1.1f;
  const ExtraChannels extra{3, values.data()};
  RenderOptions options;
  ExpectMatchesReference(cloud, TestCamera(97, 70), TestPose(), options, extra);
  options.extent = FootprintExtent::kOpacityAware;
  options.near_plane = 0.2;
  options.covariance_dilation = 0.1f;
  ExpectMatchesReference(cloud, TestCamera(97, 70), TestPose(), options, extra);
}

TEST(Rasterizer, ManyOverlappingGaussiansHitTheTransmittanceStop) {
  RandomSceneOptions scene_options;
  scene_options.num_gaussians = 3000;
  scene_options.seed = 5;
  GaussianCloud cloud = RandomScene(scene_options);
  for (float& logit : cloud.opacity_logits) logit = 3.0f;
  for (float& s : cloud.log_scales) s += 1.0f;  // large, overlapping
  RenderSummary summary;
  const RenderResult fast = Render(cloud, TestCamera(), TestPose(), {}, {}, &summary);
  float max_alpha = 0.f;
  for (float a : fast.alpha) max_alpha = std::max(max_alpha, a);
  EXPECT_GT(max_alpha, 0.999f);
  EXPECT_LE(max_alpha, 1.0f - 1e-4f + 1e-7f);
  ExpectMatchesReference(cloud, TestCamera(), TestPose(), {});
}

// The blending skips each Gaussian's pixels outside the box where alpha can
// reach 1/255 (tile_lists.cc, ClipToAlphaBox), which the float mirror does
// not: the contributor counts must agree exactly, on the shapes where
// the box's margins matter: needle-thin, rotated, opacities a hair above
// 1/255 or near 1, with and without the covariance dilation.
TEST(Rasterizer, ClippedFootprintsKeepEveryContribution) {
  for (uint64_t seed = 1; seed <= 4; ++seed) {
    RandomSceneOptions scene_options;
    scene_options.num_gaussians = 800;
    scene_options.seed = 40 + seed;
    GaussianCloud cloud = RandomScene(scene_options);
    const float logits[] = {-5.5f, -5.53f, -4.0f, -2.2f, 0.0f, 2.0f, 4.6f, 8.0f};  // o from 0.0040 to 0.9997
    for (std::size_t i = 0; i < cloud.size(); ++i) {
      cloud.opacity_logits[i] = logits[i % 8];
      if (i % 3 == 0) {  // needles: one axis 300x to 3000x the others
        cloud.log_scales[3 * i + (i % 2)] += 3.0f + static_cast<float>(i % 5);
        cloud.log_scales[3 * i + 2] -= 2.0f;
      }
    }
    // Needles are ill-conditioned: the float conic (a division by
    // a c - b^2) is off the double truth by up to 6e-3 in alpha here, so
    // the decisions at the box's margins are the float arithmetic's own:
    // only its mirror can say which contributions the clip must keep.
    for (float dilation : {0.3f, 0.0f}) {
      RenderOptions options;
      options.covariance_dilation = dilation;
      ExpectMatchesFloatMirror(cloud, TestCamera(), TestPose(), options);
    }
  }
}

TEST(Rasterizer, IdenticalBytesForOneAndTwoThreads) {
  RandomSceneOptions scene_options;
  scene_options.num_gaussians = 20000;  // enough for several binning chunks
  scene_options.sh_degree = 2;
  const GaussianCloud cloud = RandomScene(scene_options);
  std::vector<float> values(cloud.size(), 0.5f);
  RenderOptions options;
  options.num_threads = 1;
  const RenderResult one = Render(cloud, TestCamera(320, 240), TestPose(), options, {1, values.data()});
  options.num_threads = 2;
  const RenderResult two = Render(cloud, TestCamera(320, 240), TestPose(), options, {1, values.data()});
  const auto same_bytes = [](const auto& a, const auto& b) {
    return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(a[0])) == 0;
  };
  EXPECT_TRUE(same_bytes(one.rgb, two.rgb));
  EXPECT_TRUE(same_bytes(one.alpha, two.alpha));
  EXPECT_TRUE(same_bytes(one.depth, two.depth));
  EXPECT_TRUE(same_bytes(one.depth_median, two.depth_median));
  EXPECT_TRUE(same_bytes(one.n_contrib, two.n_contrib));
  EXPECT_TRUE(same_bytes(one.extra, two.extra));
}

// One isotropic Gaussian on the optical axis: the EWA 2D covariance is
// exactly (f s / z)^2 I + 0.3 I, so alpha has a closed form.
TEST(Rasterizer, SingleGaussianAlphaProfileIsClosedForm) {
  PinholeCamera camera;
  camera.width = 64;
  camera.height = 48;
  camera.fx = camera.fy = 50.0;
  camera.cx = 31.25;
  camera.cy = 23.5;
  const double z = 2.0, s = 0.1, opacity = 0.8;
  GaussianCloud cloud;
  cloud.resize(1);
  cloud.means = {0.f, 0.f, static_cast<float>(z)};
  cloud.log_scales.assign(3, static_cast<float>(std::log(s)));
  cloud.rotations = {1.f, 0.f, 0.f, 0.f};
  cloud.opacity_logits[0] = static_cast<float>(std::log(opacity / (1 - opacity)));
  cloud.sh = {static_cast<float>(0.5 / kShC0), 0.f, static_cast<float>(-0.5 / kShC0)};  // rgb (1, 0.5, 0)

  RenderOptions options;
  options.background[1] = 1.0f;
  const RenderResult r = Render(cloud, camera, Rigid3d(), options);
  const double sigma2 = std::pow(camera.fx * s / z, 2) + 0.3;
  const double radius = std::ceil(3.0 * std::sqrt(sigma2));
  int covered = 0;
  for (int y = 0; y < camera.height; ++y) {
    for (int x = 0; x < camera.width; ++x) {
      const double dx = x - camera.cx, dy = y - camera.cy;
      double expected = std::min(0.99, opacity * std::exp(-0.5 * (dx * dx + dy * dy) / sigma2));
      if (std::abs(dx) > radius || std::abs(dy) > radius || expected < 1.0 / 255.0) expected = 0.0;
      const std::size_t p = static_cast<std::size_t>(y) * camera.width + x;
      ASSERT_NEAR(r.alpha[p], expected, 2e-6) << "pixel " << x << "," << y;
      ASSERT_NEAR(r.rgb[3 * p + 0], expected * 1.0, 2e-6);
      ASSERT_NEAR(r.rgb[3 * p + 1], expected * 0.5 + (1 - expected), 2e-6);
      ASSERT_NEAR(r.rgb[3 * p + 2], 0.0, 2e-6);
      if (expected > 0) {
        ++covered;
        EXPECT_NEAR(r.depth[p], z, 1e-6);
        EXPECT_EQ(r.n_contrib[p], 1u);
        EXPECT_FLOAT_EQ(r.depth_median[p], expected >= 0.5 ? static_cast<float>(z) : 0.f);
      }
    }
  }
  EXPECT_GT(covered, 50);
}

TEST(Rasterizer, NearPlaneCullIsAnOption) {
  GaussianCloud cloud;
  cloud.resize(1);
  cloud.means = {0.f, 0.f, 0.1f};
  cloud.log_scales.assign(3, std::log(0.001f));
  cloud.rotations = {1.f, 0.f, 0.f, 0.f};
  cloud.opacity_logits[0] = 4.f;
  const PinholeCamera camera = TestCamera();
  RenderOptions options;
  options.near_plane = 0.2;  // INRIA's value culls it
  RenderSummary summary;
  Render(cloud, camera, Rigid3d(), options, {}, &summary);
  EXPECT_EQ(summary.num_visible, 0u);
  options.near_plane = 0.01;
  Render(cloud, camera, Rigid3d(), options, {}, &summary);
  EXPECT_EQ(summary.num_visible, 1u);
}

TEST(Rasterizer, RejectsInvalidInput) {
  const GaussianCloud cloud = RandomScene({});
  RenderOptions options;
  options.near_plane = -1.0;
  EXPECT_THROW(Render(cloud, TestCamera(), TestPose(), options), std::invalid_argument);
  options = {};
  options.sh_degree = 7;
  EXPECT_THROW(Render(cloud, TestCamera(), TestPose(), options), std::invalid_argument);
  PinholeCamera camera = TestCamera();
  camera.fx = 0;
  EXPECT_THROW(Render(cloud, camera, TestPose()), std::invalid_argument);
  GaussianCloud broken = cloud;
  broken.sh.pop_back();
  EXPECT_THROW(Render(broken, TestCamera(), TestPose()), std::invalid_argument);
  EXPECT_THROW(Render(cloud, TestCamera(), TestPose(), {}, {2, nullptr}), std::invalid_argument);
}

// Equal depths are blended in index order (the reference's tie-break).
TEST(Rasterizer, EqualDepthsKeepIndexOrder) {
  RandomSceneOptions scene_options;
  scene_options.num_gaussians = 500;
  GaussianCloud cloud = RandomScene(scene_options);
  // Three fronto-parallel planes of an identity-pose camera, so that the
  // view depths are exactly 1, 2 and 3 and many Gaussians tie.
  const Rigid3d pose;
  const PinholeCamera camera = TestCamera();
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const float z = static_cast<float>(1 + i % 3);
    const float u = static_cast<float>((i * 37) % camera.width), v = static_cast<float>((i * 11) % camera.height);
    cloud.means[3 * i + 0] = static_cast<float>((u - camera.cx) / camera.fx) * z;
    cloud.means[3 * i + 1] = static_cast<float>((v - camera.cy) / camera.fy) * z;
    cloud.means[3 * i + 2] = z;
  }
  // Means on integer pixels put pixel centres exactly on footprint edges:
  // 2.2 % of the frame measured ambiguous, hence 7 %.
  ExpectMatchesReference(cloud, camera, pose, {}, {}, 0.07);
}

TEST(Rasterizer, RendererReusesItsMemoryAcrossFrameSizes) {
  const GaussianCloud big = RandomScene({.num_gaussians = 2000, .sh_degree = 1, .seed = 7});
  const GaussianCloud small = RandomScene({.num_gaussians = 100, .sh_degree = 0, .seed = 8});
  std::vector<float> values(big.size() * 2, 0.25f);
  Renderer renderer;
  RenderResult result;
  for (int round = 0; round < 2; ++round) {
    renderer.Render(big, TestCamera(120, 90), TestPose(), {}, {2, values.data()}, &result);
    const RenderResult expected_big = Render(big, TestCamera(120, 90), TestPose(), {}, {2, values.data()});
    EXPECT_EQ(result.rgb, expected_big.rgb);
    EXPECT_EQ(result.extra, expected_big.extra);
    renderer.Render(small, TestCamera(40, 30), TestPose(), {}, {}, &result);
    const RenderResult expected_small = Render(small, TestCamera(40, 30), TestPose());
    EXPECT_EQ(result.width, 40);
    EXPECT_EQ(result.num_extra, 0);
    EXPECT_TRUE(result.extra.empty());
    EXPECT_EQ(result.rgb, expected_small.rgb);
    EXPECT_EQ(result.depth_median, expected_small.depth_median);
    EXPECT_EQ(result.n_contrib, expected_small.n_contrib);
  }
}

TEST(Rasterizer, EmptyCloudGivesBackground) {
  GaussianCloud cloud;
  RenderOptions options;
  options.background[0] = 0.25f;
  const RenderResult r = Render(cloud, TestCamera(), TestPose(), options);
  for (std::size_t p = 0; p < r.alpha.size(); ++p) {
    ASSERT_EQ(r.alpha[p], 0.f);
    ASSERT_EQ(r.rgb[3 * p], 0.25f);
    ASSERT_EQ(r.depth[p], 0.f);
  }
}

}  // namespace
}  // namespace ugs
