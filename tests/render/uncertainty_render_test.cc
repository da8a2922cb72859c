#include "ugs/render/uncertainty_render.h"

#include <gtest/gtest.h>

#include <cmath>

#include "render_support/random_scene.h"
#include "render_support/reference_renderer.h"

namespace ugs {
namespace {

// One Gaussian on the optical axis at depth z: where it is the only
// contributor, Eq. 7 gives v z alpha and the released rule log(v z alpha - min + 1e-6).
TEST(UncertaintyRender, SingleGaussianFollowsBothRules) {
  GaussianCloud cloud;
  cloud.resize(1);
  cloud.means = {0.f, 0.f, 2.f};
  cloud.log_scales.assign(3, std::log(0.1f));
  cloud.rotations = {1.f, 0.f, 0.f, 0.f};
  cloud.opacity_logits[0] = 1.f;
  const PinholeCamera camera = testing::TestCamera(40, 30);
  const std::vector<float> v = {0.7f};
  Renderer renderer;
  RenderResult render;
  std::vector<float> paper, released;
  RenderWithUncertainty(renderer, cloud, v, camera, Rigid3d(), {}, UncertaintyComposite::kPaperEq7, &render, &paper);
  RenderWithUncertainty(renderer, cloud, v, camera, Rigid3d(), {}, UncertaintyComposite::kReleasedCode, &render,
                        &released);
  float min_composite = 1e30f;
  for (std::size_t p = 0; p < render.alpha.size(); ++p)
    if (render.n_contrib[p] == 1) min_composite = std::min(min_composite, 0.7f * 2.f * render.alpha[p]);
  int covered = 0;
  for (std::size_t p = 0; p < render.alpha.size(); ++p) {
    if (render.n_contrib[p] == 0) {
      EXPECT_EQ(paper[p], 0.f);
      EXPECT_EQ(released[p], 0.f);
      continue;
    }
    ++covered;
    const float expected = 0.7f * 2.f * render.alpha[p];
    EXPECT_NEAR(paper[p], expected, 1e-6f);
    EXPECT_NEAR(released[p], std::log(expected - min_composite + 1e-6f), 1e-3f);
  }
  EXPECT_GT(covered, 20);
}

// On a random scene, Eq. 7 equals the reference renderer's composite of
// v_i z_i divided by the number of contributors.
TEST(UncertaintyRender, Eq7MatchesTheReferenceComposite) {
  const GaussianCloud cloud = testing::RandomScene({.num_gaussians = 300, .seed = 3});
  std::vector<float> v(cloud.size());
  for (std::size_t i = 0; i < v.size(); ++i) v[i] = 0.1f + static_cast<float>(i % 7);
  const Rigid3d pose = testing::TestPose();
  const PinholeCamera camera = testing::TestCamera();
  Renderer renderer;
  RenderResult render;
  std::vector<float> u;
  RenderWithUncertainty(renderer, cloud, v, camera, pose, {}, UncertaintyComposite::kPaperEq7, &render, &u);
  const std::vector<float> weighted = DepthWeightedValues(cloud, v, pose);
  const testing::ReferenceImage image = testing::ReferenceRenderWithMargins(cloud, camera, pose, {}, {1, weighted.data()});
  const RenderResult& reference = image.result;
  EXPECT_LE(image.num_ambiguous, u.size() / 100);
  for (std::size_t p = 0; p < u.size(); ++p) {
    if (image.ambiguous[p]) continue;  // a blending decision within float rounding of its threshold
    const float expected = reference.n_contrib[p] ? reference.extra[p] / reference.n_contrib[p] : 0.f;
    ASSERT_NEAR(u[p], expected, 1e-5f * (1.f + std::abs(expected)));
  }
}

TEST(UncertaintyRender, RejectsBadValuesAndNames) {
  const GaussianCloud cloud = testing::RandomScene({.num_gaussians = 10});
  EXPECT_THROW(DepthWeightedValues(cloud, std::vector<float>(9, 1.f), Rigid3d()), std::invalid_argument);
  std::vector<float> v(10, 1.f);
  v[4] = std::nanf("");
  EXPECT_THROW(DepthWeightedValues(cloud, v, Rigid3d()), std::invalid_argument);
  EXPECT_EQ(ParseUncertaintyComposite("paper"), UncertaintyComposite::kPaperEq7);
  EXPECT_EQ(ParseUncertaintyComposite("released"), UncertaintyComposite::kReleasedCode);
  EXPECT_THROW(ParseUncertaintyComposite("eq7"), std::invalid_argument);
}

}  // namespace
}  // namespace ugs
