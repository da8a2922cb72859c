// The photometric alignment on the small built-in scene (the query photos
// are renders of the clean map, so the ground truth is exact), and the
// localizer's fallback to it when matching finds nothing.
#include "ugs/localize/photometric_alignment.h"

#include <gtest/gtest.h>

#include <cmath>

#include "small_scene.h"
#include "ugs/localize/particles.h"
#include "ugs/localizer.h"

namespace ugs {
namespace {

using namespace test;  // the shared small scene, Photo, CentreError, AngleDeg

TEST(PhotometricAlignment, ConvergesFromAnOffsetStart) {
  const SmallScene& s = GetSmallScene();
  MapRenderer renderer;
  for (int view : {1, 4}) {
    const Rigid3d truth = s.scene.query_views.images[view].cam_from_world;
    const Image photo = Photo(s, truth);
    const Rigid3d start = PerturbPose(truth, 0.04, 1.5, PerturbationFrame::kCameraCentre, 7 + view);
    ASSERT_GT(CentreError(start, truth), 0.02);
    PhotometricAlignmentOptions o;
    o.search_candidates = 0;  // the Gauss-Newton alone
    const PhotometricAlignmentSummary r = AlignPhotometric(renderer, s.scene.clean, s.camera, photo, start, o);
    ASSERT_TRUE(r.success) << r.failure_reason;
    EXPECT_GT(r.final_zncc, r.initial_zncc);
    EXPECT_GT(r.final_zncc, 0.99);
    // The photo is a render of this map: Gauss-Newton lands on the truth
    // to its stopping tolerance, measured 4.0e-7 m / 8.1e-6 deg worst.
    EXPECT_LT(CentreError(r.cam_from_world, truth), 2e-6) << "view " << view;
    EXPECT_LT(AngleDeg(r.cam_from_world, truth), 4e-5) << "view " << view;
    EXPECT_EQ(r.num_starts, 1);
    EXPECT_GT(r.num_renders, r.num_iterations);
    EXPECT_GT(r.num_gaussians, 0u);
    EXPECT_LE(r.num_gaussians, s.scene.clean.size());
  }
}

TEST(PhotometricAlignment, MultiStartIsDeterministicAndNoWorse) {
  const SmallScene& s = GetSmallScene();
  const Rigid3d truth = s.scene.query_views.images[2].cam_from_world;
  const Image photo = Photo(s, truth);
  const Rigid3d start = PerturbPose(truth, 0.08, 3.0, PerturbationFrame::kCameraCentre, 3);
  PhotometricAlignmentOptions o;
  o.seed = 5;
  MapRenderer renderer;
  o.render.num_threads = 1;
  const PhotometricAlignmentSummary a = AlignPhotometric(renderer, s.scene.clean, s.camera, photo, start, o);
  o.render.num_threads = 2;
  const PhotometricAlignmentSummary b = AlignPhotometric(renderer, s.scene.clean, s.camera, photo, start, o);
  ASSERT_TRUE(a.success) << a.failure_reason;
  EXPECT_EQ(a.num_starts, o.search_starts);
  EXPECT_EQ(a.cam_from_world.translation, b.cam_from_world.translation);
  EXPECT_EQ(a.cam_from_world.rotation.coeffs(), b.cam_from_world.rotation.coeffs());
  EXPECT_LT(CentreError(a.cam_from_world, truth), 1e-6);  // measured 1.8e-7 m
}

TEST(PhotometricAlignment, NothingToAlignKeepsTheStart) {
  const SmallScene& s = GetSmallScene();
  const Rigid3d truth = s.scene.query_views.images[1].cam_from_world;
  MapRenderer renderer;
  PhotometricAlignmentOptions o;
  o.search_candidates = 8;

  Image uniform(s.camera.width, s.camera.height, 3);
  std::fill(uniform.data.begin(), uniform.data.end(), 0.5f);
  PhotometricAlignmentSummary r = AlignPhotometric(renderer, s.scene.clean, s.camera, uniform, truth, o);
  EXPECT_FALSE(r.success);
  EXPECT_NE(r.failure_reason.find("uniform"), std::string::npos) << r.failure_reason;
  EXPECT_EQ(r.cam_from_world.translation, truth.translation);

  // Far outside the room, looking away from it.
  const Rigid3d outside = CamFromWorldLookingAt({40, 0, 1.5}, {80, 0, 1.5}, {0, 0, 1});
  r = AlignPhotometric(renderer, s.scene.clean, s.camera, Photo(s, truth), outside, o);
  EXPECT_FALSE(r.success);
  EXPECT_NE(r.failure_reason.find("near the start's view"), std::string::npos) << r.failure_reason;
  EXPECT_EQ(r.cam_from_world.translation, outside.translation);
}

TEST(PhotometricAlignment, RejectsBadOptionsAndSizes) {
  const SmallScene& s = GetSmallScene();
  MapRenderer renderer;
  const Rigid3d pose = s.scene.query_views.images[0].cam_from_world;
  const Image photo = Photo(s, pose);
  auto expect = [&](const char* field, auto change) {
    PhotometricAlignmentOptions o;
    change(o);
    EXPECT_NE(o.Validate().find(field), std::string::npos) << field << ": " << o.Validate();
    EXPECT_THROW(AlignPhotometric(renderer, s.scene.clean, s.camera, photo, pose, o), std::invalid_argument);
  };
  expect("widths", [](PhotometricAlignmentOptions& o) { o.widths.clear(); });
  expect("widths[1]", [](PhotometricAlignmentOptions& o) { o.widths = {40, 4}; });
  expect("widths must increase", [](PhotometricAlignmentOptions& o) { o.widths = {80, 40}; });
  expect("render_supersampling", [](PhotometricAlignmentOptions& o) { o.render_supersampling = 0; });
  expect("max_render_width", [](PhotometricAlignmentOptions& o) { o.max_render_width = 0; });
  expect("huber_threshold", [](PhotometricAlignmentOptions& o) { o.huber_threshold = NAN; });
  expect("min_valid_fraction", [](PhotometricAlignmentOptions& o) { o.min_valid_fraction = 0; });
  expect("search_starts", [](PhotometricAlignmentOptions& o) { o.search_starts = 0; });
  expect("search_rotation_deg", [](PhotometricAlignmentOptions& o) { o.search_rotation_deg = -1; });
  EXPECT_EQ(PhotometricAlignmentOptions().Validate(), "");
  PinholeCamera wrong = s.camera;
  wrong.width += 8;
  EXPECT_THROW(AlignPhotometric(renderer, s.scene.clean, wrong, photo, pose, {}), std::invalid_argument);
}

// A matcher that never finds anything: every particle fails, and the
// default's fallback aligns the render directly.
TEST(Localizer, FallsBackToPhotometricAlignmentWhenMatchingFails) {
  const SmallScene& s = GetSmallScene();
  UncertaintyMap map;
  map.model = s.scene.clean;
  const Localizer localizer(
      std::move(map), MakeCallbackMatcher("nothing", [](const Image&, const Image&) { return std::vector<Match2D>{}; }));
  const Rigid3d truth = s.scene.query_views.images[3].cam_from_world;
  const Image photo = Photo(s, truth);
  const Rigid3d prior = PerturbPose(truth, 0.04, 1.0, PerturbationFrame::kCameraCentre, 21);
  LocalizeOptions o = NamedLocalizeConfig("default");
  o.num_particles = 2;
  ASSERT_TRUE(o.photometric_fallback);
  // With a matcher that finds nothing no feature can support the aligned
  // pose over the prior: verified, the query fails with its prior.
  ASSERT_TRUE(o.verify_low_confidence);
  LocalizeResult r = localizer.Refine(photo, s.camera, {prior}, o);
  EXPECT_EQ(r.status, QueryStatus::kFailed) << r.reason;
  EXPECT_EQ(r.pose_source, PoseSource::kPrior);
  EXPECT_NE(r.reason.find("prior 0, photometric 0"), std::string::npos) << r.reason;
  // Unverified, the aligned pose comes back.
  o.verify_low_confidence = false;
  r = localizer.Refine(photo, s.camera, {prior}, o);
  EXPECT_EQ(r.status, QueryStatus::kLowConfidence) << r.reason;
  EXPECT_NE(r.reason.find("photometric alignment"), std::string::npos) << r.reason;
  EXPECT_LT(CentreError(r.cam_from_world, truth), 1e-6) << r.reason;  // measured 2.1e-7 m
  EXPECT_FALSE(r.covariance_valid);
  EXPECT_EQ(r.pose_source, PoseSource::kPhotometric);

  o.photometric_fallback = false;
  r = localizer.Refine(photo, s.camera, {prior}, o);
  EXPECT_EQ(r.status, QueryStatus::kFailed);
  EXPECT_EQ(r.cam_from_world.translation, prior.translation);
  EXPECT_EQ(r.pose_source, PoseSource::kPrior);
}

}  // namespace
}  // namespace ugs
