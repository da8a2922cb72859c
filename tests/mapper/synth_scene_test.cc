// The built-in scene: determinism, scale, the deliberately poorly seen
// region, the imperfect map and its floaters. One small scene (6 cm spacing,
// 160 x 120) is built once and shared: it takes well under a second.
#include "ugs/mapper/synth_scene.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>

#include "ugs/mapper/synth_parts.h"

namespace ugs {
namespace {

SynthSceneOptions TestOptions(std::uint64_t seed = 7) {
  SynthSceneOptions options = SynthSceneOptions::Small();
  options.seed = seed;
  options.width = 160;
  options.height = 120;
  return options;
}

Eigen::Vector3d MeanOf(const GaussianCloud& cloud, std::size_t i) {
  return Eigen::Vector3d(cloud.means[3 * i], cloud.means[3 * i + 1], cloud.means[3 * i + 2]);
}

double OpacityOf(const GaussianCloud& cloud, std::size_t i) {
  return 1.0 / (1.0 + std::exp(-double(cloud.opacity_logits[i])));
}

template <class T>
bool SameBytes(const std::vector<T>& a, const std::vector<T>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0;
}

bool SameCloud(const GaussianCloud& a, const GaussianCloud& b) {
  return a.sh_degree == b.sh_degree && SameBytes(a.means, b.means) && SameBytes(a.log_scales, b.log_scales) &&
         SameBytes(a.rotations, b.rotations) && SameBytes(a.opacity_logits, b.opacity_logits) &&
         SameBytes(a.sh, b.sh);
}

bool SamePoses(const CameraSet& a, const CameraSet& b) {
  if (a.images.size() != b.images.size()) return false;
  for (std::size_t k = 0; k < a.images.size(); ++k) {
    if (a.images[k].cam_from_world.ToMatrix4() != b.images[k].cam_from_world.ToMatrix4()) return false;
    if (a.images[k].name != b.images[k].name) return false;
  }
  return true;
}

class SynthSceneTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { scene_ = new SynthScene(MakeSynthScene(TestOptions())); }
  static void TearDownTestSuite() {
    delete scene_;
    scene_ = nullptr;
  }
  static const SynthScene& scene() { return *scene_; }

 private:
  static SynthScene* scene_;
};
SynthScene* SynthSceneTest::scene_ = nullptr;

TEST(SynthSceneOptionsTest, DefaultsAreValidAndErrorsNameTheField) {
  EXPECT_EQ(SynthSceneOptions().Validate(), "");
  EXPECT_EQ(SynthSceneOptions::Small().Validate(), "");
  SynthSceneOptions options;
  options.width = 0;
  EXPECT_NE(options.Validate().find("width"), std::string::npos);
  EXPECT_NE(options.Validate().find("0"), std::string::npos);
  options = SynthSceneOptions();
  options.gaussian_spacing = 0.001;
  EXPECT_NE(options.Validate().find("gaussian_spacing"), std::string::npos);
  options = SynthSceneOptions();
  options.imperfect.num_floaters = -3;
  EXPECT_NE(options.Validate().find("num_floaters"), std::string::npos);
  EXPECT_NE(options.Validate().find("-3"), std::string::npos);
  EXPECT_THROW(MakeSynthScene(options), std::invalid_argument);
}

TEST_F(SynthSceneTest, SameSeedGivesIdenticalBytesRegardlessOfThreads) {
  SynthSceneOptions options = TestOptions();
  options.num_threads = 1;
  const SynthScene again = MakeSynthScene(options);
  EXPECT_TRUE(SameCloud(scene().clean, again.clean));
  EXPECT_TRUE(SameCloud(scene().imperfect, again.imperfect));
  EXPECT_TRUE(SamePoses(scene().training_views, again.training_views));
  EXPECT_TRUE(SamePoses(scene().query_views, again.query_views));
  EXPECT_EQ(scene().view_counts, again.view_counts);
}

TEST_F(SynthSceneTest, DifferentSeedGivesADifferentScene) {
  const SynthScene other = MakeSynthScene(TestOptions(8));
  EXPECT_FALSE(SameCloud(scene().clean, other.clean));
  EXPECT_FALSE(SameCloud(scene().imperfect, other.imperfect));
  EXPECT_FALSE(SamePoses(scene().training_views, other.training_views));
}

TEST_F(SynthSceneTest, IsARoomOfAbout4By4By3Metres) {
  const GaussianCloud& cloud = scene().clean;
  ASSERT_EQ(cloud.Validate(), "");
  Eigen::Vector3d lo = MeanOf(cloud, 0), hi = lo;
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    lo = lo.cwiseMin(MeanOf(cloud, i));
    hi = hi.cwiseMax(MeanOf(cloud, i));
  }
  const Eigen::Vector3d size = hi - lo;
  EXPECT_NEAR(size.x(), 4.0, 0.1);
  EXPECT_NEAR(size.y(), 4.0, 0.1);
  EXPECT_NEAR(size.z(), 3.0, 0.1);
  EXPECT_NEAR(lo.z(), 0.0, 0.05);  // floor at z = 0
  EXPECT_EQ(scene().surface_of.size(), cloud.size());
  EXPECT_EQ(cloud.sh_degree, 1);
  // 6 cm spacing: ~24k Gaussians; the default 2 cm: ~210k.
  EXPECT_GT(cloud.size(), 15000u);
  EXPECT_LT(cloud.size(), 40000u);
}

TEST_F(SynthSceneTest, DiscsAreFlat) {
  const GaussianCloud& cloud = scene().clean;
  for (std::size_t i = 0; i < cloud.size(); i += 97) {
    const float* s = &cloud.log_scales[3 * i];
    EXPECT_LT(std::exp(s[2]) * 10, std::min(std::exp(s[0]), std::exp(s[1]))) << "Gaussian " << i;
  }
}

TEST_F(SynthSceneTest, CamerasAreInsideTheRoomAndRoughlyLevel) {
  for (const CameraSet* set : {&scene().training_views, &scene().query_views}) {
    for (const PosedImage& view : set->images) {
      const Eigen::Vector3d centre = CameraCentreInWorld(view.cam_from_world);
      EXPECT_TRUE(scene().room.Contains(centre)) << view.name << " at " << centre.transpose();
      // Camera +y (image down) in the world: mostly -z, i.e. little roll.
      const Eigen::Vector3d right = view.cam_from_world.rotation.conjugate() * Eigen::Vector3d::UnitX();
      EXPECT_LT(std::abs(right.z()), 0.2) << view.name;
      EXPECT_EQ(view.camera.width, 160);
      EXPECT_NEAR(view.camera.fx, 525.0 * 160 / 640, 1e-9);
    }
  }
  EXPECT_EQ(scene().training_views.images.size(), 100u);
  EXPECT_EQ(scene().query_views.images.size(), 20u);
}

TEST_F(SynthSceneTest, PoorlySeenRegionHasOneOrTwoViewsAndTheRestTenOrMore) {
  const CoverageSummary coverage = SummarizeCoverage(scene());
  ASSERT_GT(coverage.region_gaussians, 100u);
  EXPECT_GE(coverage.region_seen_by_1_or_2, 0.97 * coverage.region_gaussians);
  EXPECT_EQ(coverage.region_seen_by_more, 0u);
  const std::size_t rest_seen = coverage.rest_gaussians - coverage.rest_unseen;
  EXPECT_GE(coverage.rest_seen_by_10_or_more, 0.85 * rest_seen);
  EXPECT_GE(coverage.rest_median_views, 12);
  // Unobservable (under objects, the table's leg behind its foot) stays small.
  EXPECT_LT(coverage.rest_unseen, 0.05 * coverage.rest_gaussians);

  // And only the peek views see it.
  for (std::size_t i = 0; i < scene().clean.size(); ++i) {
    if (!scene().poorly_seen.box.Contains(MeanOf(scene().clean, i)) || scene().view_counts[i] == 0) continue;
    const int primary = scene().primary_view[i];
    EXPECT_TRUE(std::find(scene().peek_training_views.begin(), scene().peek_training_views.end(), primary) !=
                scene().peek_training_views.end())
        << "Gaussian " << i << " primary view " << primary;
  }
}

TEST_F(SynthSceneTest, ImperfectMapMovesPoorlySeenGeometryMore) {
  const SynthScene& s = scene();
  ASSERT_EQ(s.imperfect.size(), s.clean.size() + s.num_floaters);
  double region_sum = 0, rest_sum = 0;
  std::size_t region_n = 0, rest_n = 0;
  for (std::size_t i = 0; i < s.clean.size(); ++i) {
    const double moved = (MeanOf(s.imperfect, i) - MeanOf(s.clean, i)).norm();
    EXPECT_NEAR(moved, std::abs(s.displacement[i]), 1e-4);
    if (s.poorly_seen.box.Contains(MeanOf(s.clean, i))) {
      region_sum += moved, ++region_n;
    } else if (s.view_counts[i] >= 10) {
      rest_sum += moved, ++rest_n;
    }
  }
  ASSERT_GT(region_n, 0u);
  ASSERT_GT(rest_n, 0u);
  const double region_mean = region_sum / region_n, rest_mean = rest_sum / rest_n;
  EXPECT_GT(region_mean, 0.02);   // centimetres where 1-2 views saw it
  EXPECT_LT(rest_mean, 0.006);    // millimetres where 10+ did
  EXPECT_GT(region_mean / rest_mean, 5.0);
}

TEST_F(SynthSceneTest, FloatersAreSmallSemiTransparentAndNearPoorlySeenSurfaces) {
  const SynthScene& s = scene();
  EXPECT_EQ(s.num_floaters, 300u);
  std::vector<Eigen::Vector3d> poorly_seen;
  for (std::size_t i = 0; i < s.clean.size(); ++i)
    if (s.view_counts[i] >= 1 && s.view_counts[i] <= 2) poorly_seen.push_back(MeanOf(s.clean, i));
  ASSERT_FALSE(poorly_seen.empty());
  for (std::size_t f = s.clean.size(); f < s.imperfect.size(); ++f) {
    const Eigen::Vector3d p = MeanOf(s.imperfect, f);
    EXPECT_LT(OpacityOf(s.imperfect, f), 0.6);
    EXPECT_LT(std::exp(s.imperfect.log_scales[3 * f]), 0.05);
    double nearest = 1e9;
    for (const Eigen::Vector3d& q : poorly_seen) nearest = std::min(nearest, (p - q).norm());
    EXPECT_LT(nearest, 0.8) << "floater " << f;
  }
}

TEST(SynthTrajectoryTest, LookAtPutsTheTargetOnTheOpticalAxis) {
  const Eigen::Vector3d centre(0.3, -1.0, 1.5), target(-1.0, 2.0, 0.7);
  const Rigid3d pose = LookAt(centre, target);
  const Eigen::Vector3d in_camera = pose * target;
  EXPECT_NEAR(in_camera.x(), 0.0, 1e-9);
  EXPECT_NEAR(in_camera.y(), 0.0, 1e-9);
  EXPECT_NEAR(in_camera.z(), (target - centre).norm(), 1e-9);
  // World up is image up (camera -y).
  const Eigen::Vector3d up_in_camera = pose.rotation * Eigen::Vector3d::UnitZ();
  EXPECT_LT(up_in_camera.y(), 0.0);
  EXPECT_NEAR(up_in_camera.x(), 0.0, 1e-9);
}

}  // namespace
}  // namespace ugs
