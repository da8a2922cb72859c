#include "ugs/localize/lifting.h"

#include <gtest/gtest.h>

#include <cmath>

#include "ugs/render/rasterizer.h"

namespace ugs {
namespace {

// An opaque fronto-parallel wall of small discs at depth z in front of the
// camera (which looks down +z from the origin): every Gaussian mean lies at
// depth z, so the rendered expected and median depths are exactly z.
GaussianCloud Wall(double z, double half_extent, double spacing) {
  const int n = int(std::ceil(2 * half_extent / spacing)) + 1;
  GaussianCloud cloud;
  cloud.sh_degree = 0;
  cloud.resize(std::size_t(n) * n);
  std::size_t i = 0;
  for (int a = 0; a < n; ++a)
    for (int b = 0; b < n; ++b, ++i) {
      cloud.means[3 * i] = float(-half_extent + a * spacing);
      cloud.means[3 * i + 1] = float(-half_extent + b * spacing);
      cloud.means[3 * i + 2] = float(z);
      cloud.log_scales[3 * i] = cloud.log_scales[3 * i + 1] = float(std::log(spacing));
      cloud.log_scales[3 * i + 2] = float(std::log(1e-4));
      cloud.rotations[4 * i] = 1;
      cloud.opacity_logits[i] = 6;
      cloud.sh[3 * i] = float((a % 2) * 1.0);
    }
  return cloud;
}

// Both clouds in one.
GaussianCloud Joined(const GaussianCloud& a, const GaussianCloud& b) {
  GaussianCloud both;
  both.sh_degree = 0;
  both.resize(a.size() + b.size());
  std::size_t i = 0;
  for (const GaussianCloud* part : {&a, &b})
    for (std::size_t j = 0; j < part->size(); ++j, ++i) {
      for (int k = 0; k < 3; ++k) both.means[3 * i + k] = part->means[3 * j + k];
      for (int k = 0; k < 3; ++k) both.log_scales[3 * i + k] = part->log_scales[3 * j + k];
      for (int k = 0; k < 4; ++k) both.rotations[4 * i + k] = part->rotations[4 * j + k];
      both.opacity_logits[i] = part->opacity_logits[j];
      for (int k = 0; k < 3; ++k) both.sh[3 * i + k] = part->sh[3 * j + k];
    }
  return both;
}

PinholeCamera TestCamera() {
  PinholeCamera camera;
  camera.width = 96;
  camera.height = 72;
  camera.fx = camera.fy = 80;
  // Off-centre on purpose: a half-pixel slip in the convention moves every
  // lifted point by 0.5 z / f (about 1e-2 z here).
  camera.cx = 41.0;
  camera.cy = 37.5;
  return camera;
}

TEST(Lifting, RenderPixelsReturnTheSurfacePointsOfAKnownScene) {
  const PinholeCamera camera = TestCamera();
  // A camera pose that is not the identity, so the world transform is used.
  const Rigid3d world_from_cam(Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 3).normalized())),
                               Eigen::Vector3d(0.4, -0.2, 1.0));
  const Rigid3d cam_from_world = world_from_cam.Inverse();
  for (double z : {0.8, 2.0, 5.0}) {
    GaussianCloud wall = Wall(z, 3.0 * z, 0.02 * z);
    // The wall is built in camera coordinates; move it to the world.
    for (std::size_t i = 0; i < wall.size(); ++i) {
      const Eigen::Vector3d p(wall.means[3 * i], wall.means[3 * i + 1], wall.means[3 * i + 2]);
      const Eigen::Vector3d w = world_from_cam * p;
      for (int k = 0; k < 3; ++k) wall.means[3 * i + k] = float(w[k]);
      const Eigen::Quaterniond q = world_from_cam.rotation;
      wall.rotations[4 * i] = float(q.w());
      wall.rotations[4 * i + 1] = float(q.x());
      wall.rotations[4 * i + 2] = float(q.y());
      wall.rotations[4 * i + 3] = float(q.z());
    }
    const RenderResult render = Render(wall, camera, cam_from_world);
    for (LiftingDepth kind : {LiftingDepth::kExpected, LiftingDepth::kMedian}) {
      const RenderedGeometry geometry = RenderedGeometry::FromRender(render, kind);
      LiftingOptions options;
      int lifted_count = 0;
      for (double v = 4; v < camera.height - 4; v += 3.37)
        for (double u = 4; u < camera.width - 4; u += 2.91) {
          LiftedPoint lifted;
          ASSERT_TRUE(LiftPixel({u, v}, geometry, camera, cam_from_world, options, &lifted)) << u << " " << v;
          // The ray through (u, v) meets the plane z_cam = z at:
          const Eigen::Vector3d expected_in_cam((u - camera.cx) / camera.fx * z, (v - camera.cy) / camera.fy * z, z);
          const Eigen::Vector3d expected = world_from_cam * expected_in_cam;
          EXPECT_LT((lifted.point3D_in_world - expected).norm(), 1e-4 * z) << "z " << z << " at " << u << ", " << v;
          // And reprojects onto the pixel it came from.
          const Eigen::Vector3d back = cam_from_world * lifted.point3D_in_world;
          EXPECT_NEAR(camera.fx * back.x() / back.z() + camera.cx, u, 1e-6);
          EXPECT_NEAR(camera.fy * back.y() / back.z() + camera.cy, v, 1e-6);
          ++lifted_count;
        }
      EXPECT_GT(lifted_count, 500);
    }
  }
}

TEST(Lifting, GatesOnAlphaBorderAndEmptyPixels) {
  const PinholeCamera camera = TestCamera();
  // A wall that covers only the left half of the image.
  GaussianCloud wall = Wall(2.0, 1.0, 0.03);
  for (std::size_t i = 0; i < wall.size(); ++i) wall.means[3 * i] -= 1.05f;
  const RenderResult render = Render(wall, camera, Rigid3d());
  const RenderedGeometry geometry = RenderedGeometry::FromRender(render, LiftingDepth::kMedian);
  LiftingOptions options;
  LiftedPoint lifted;
  EXPECT_TRUE(LiftPixel({20, 36}, geometry, camera, Rigid3d(), options, &lifted));
  EXPECT_FALSE(LiftPixel({80, 36}, geometry, camera, Rigid3d(), options, &lifted)) << "empty space";
  EXPECT_FALSE(LiftPixel({1.0, 36}, geometry, camera, Rigid3d(), options, &lifted)) << "inside the border margin";
  EXPECT_FALSE(LiftPixel({20, 70.5}, geometry, camera, Rigid3d(), options, &lifted)) << "inside the border margin";
  EXPECT_FALSE(LiftPixel({NAN, 36}, geometry, camera, Rigid3d(), options, &lifted));
  options.border_margin = 0;
  EXPECT_TRUE(LiftPixel({1.0, 36}, geometry, camera, Rigid3d(), options, &lifted));
  // Near the wall's edge the alpha gate decides.
  int low_alpha = 0;
  for (int x = 0; x < camera.width; ++x) {
    const float a = render.alpha[36 * camera.width + x];
    if (a > 0.01f && a < 0.5f) {
      ++low_alpha;
      EXPECT_FALSE(LiftPixel({double(x), 36}, geometry, camera, Rigid3d(), options, &lifted)) << x;
    }
  }
  EXPECT_GT(low_alpha, 0) << "the test needs a soft edge";
}

TEST(Lifting, DoesNotInterpolateAcrossDepthEdges) {
  PinholeCamera camera = TestCamera();
  GaussianCloud near_wall = Wall(1.0, 0.5, 0.01);
  for (std::size_t i = 0; i < near_wall.size(); ++i) near_wall.means[3 * i] -= 0.5f;  // left half, x < 0
  GaussianCloud far_wall = Wall(3.0, 4.0, 0.04);
  const GaussianCloud both = Joined(near_wall, far_wall);
  const RenderResult render = Render(both, camera, Rigid3d());
  const RenderedGeometry geometry = RenderedGeometry::FromRender(render, LiftingDepth::kMedian);
  LiftingOptions options;
  for (double u = 5; u < camera.width - 5; u += 0.25) {
    LiftedPoint lifted;
    if (!LiftPixel({u, 36.3}, geometry, camera, Rigid3d(), options, &lifted)) continue;
    // Every lifted depth is one of the two surfaces, never in between.
    EXPECT_TRUE(std::abs(lifted.depth - 1.0) < 1e-3 || std::abs(lifted.depth - 3.0) < 1e-3)
        << "u " << u << " depth " << lifted.depth;
  }
}

TEST(Lifting, GatesPixelsWhoseTwoDepthsDisagree) {
  // A faint veil (a floater layer) at depth 1 over the left half, in front
  // of an opaque wall at 3: there the veil leaves T above 0.5, so the median
  // depth is the wall's while the expected depth is pulled towards 1.
  const PinholeCamera camera = TestCamera();
  GaussianCloud veil = Wall(1.0, 0.5, 0.01);
  for (std::size_t i = 0; i < veil.size(); ++i) {
    veil.means[3 * i] -= 0.55f;
    veil.opacity_logits[i] = -3.5f;  // the overlapping discs add up to an alpha of about 0.2
  }
  const RenderResult render = Render(Joined(veil, Wall(3.0, 4.0, 0.04)), camera, Rigid3d());
  const RenderedGeometry geometry = RenderedGeometry::FromRender(render, LiftingDepth::kMedian);
  LiftingOptions options;
  LiftedPoint lifted;
  const Eigen::Vector2d behind_veil(20, 36), clear(80, 36);
  const std::size_t veiled = 36 * camera.width + 20;
  ASSERT_NEAR(render.depth_median[veiled], 3.0, 1e-3);
  ASSERT_LT(render.depth[veiled], 2.9) << "the test needs the veil to pull the expected depth";
  EXPECT_TRUE(LiftPixel(behind_veil, geometry, camera, Rigid3d(), options, &lifted)) << "no gate by default";
  EXPECT_NEAR(lifted.depth, 3.0, 1e-3);
  options.max_depth_disagreement = 0.02;
  EXPECT_FALSE(LiftPixel(behind_veil, geometry, camera, Rigid3d(), options, &lifted));
  EXPECT_TRUE(LiftPixel(clear, geometry, camera, Rigid3d(), options, &lifted));
  // The gate reads the other depth whichever one is lifted.
  const RenderedGeometry expected = RenderedGeometry::FromRender(render, LiftingDepth::kExpected);
  EXPECT_FALSE(LiftPixel(behind_veil, expected, camera, Rigid3d(), options, &lifted));
  EXPECT_TRUE(LiftPixel(clear, expected, camera, Rigid3d(), options, &lifted));
  options.max_depth_disagreement = -0.1;
  EXPECT_NE(options.Validate().find("max_depth_disagreement"), std::string::npos);
}

TEST(Lifting, OptionsValidateAndParse) {
  EXPECT_EQ(LiftingOptions().Validate(), "");
  LiftingOptions o;
  o.min_alpha = 1.5;
  EXPECT_NE(o.Validate().find("min_alpha"), std::string::npos);
  o = {};
  o.border_margin = -1;
  EXPECT_NE(o.Validate().find("border_margin"), std::string::npos);
  EXPECT_EQ(ParseLiftingDepth("median"), LiftingDepth::kMedian);
  EXPECT_EQ(ParseLiftingDepth("expected"), LiftingDepth::kExpected);
  EXPECT_THROW(ParseLiftingDepth("mean"), std::invalid_argument);
}

}  // namespace
}  // namespace ugs
