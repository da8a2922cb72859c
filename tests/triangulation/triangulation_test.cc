// The triangulator on a rendered scene with analytic geometry (points must
// lie on the true surfaces), its filters, determinism, masks and input errors.
#include "ugs/triangulation/triangulation.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include "synthetic_corner.h"
#include "ugs/match/features.h"

namespace ugs {
namespace {

using test::CornerScene;
using test::GetCornerScene;

std::vector<TriangulationView> Views(const CornerScene& s) {
  std::vector<TriangulationView> views;
  for (std::size_t k = 0; k < s.photos.size(); ++k) views.push_back({&s.photos[k], nullptr, s.camera, s.cam_from_world[k]});
  return views;
}

double Quantile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  return v[static_cast<std::size_t>(q * (v.size() - 1))];
}

struct Result {
  TriangulatedPoints points;
  TriangulationSummary summary;
};

Result Triangulate(const TriangulationOptions& options, const std::vector<TriangulationView>& views) {
  Result r;
  r.points = TriangulatePoints(views, options, &r.summary);
  return r;
}

// Default options on 2 threads (the target machine's cores).
const Result& DefaultRun() {
  static const Result run = [] {
    TriangulationOptions options;
    options.num_threads = 2;
    return Triangulate(options, Views(GetCornerScene()));
  }();
  return run;
}

// Every kept point was seen by two cameras at least the minimum angle apart:
// the largest angle between the centres of the cameras that see it (in front,
// inside the image) bounds that of its inliers.
double LargestVisibleAngleDeg(const CornerScene& s, const Eigen::Vector3d& x) {
  std::vector<Eigen::Vector3d> directions;
  for (const Rigid3d& pose : s.cam_from_world) {
    const Eigen::Vector3d c = pose * x;
    if (c.z() <= 0) continue;
    const Eigen::Vector2d p = s.camera.Project(c);
    if (p.x() < -0.5 || p.y() < -0.5 || p.x() > s.camera.width - 0.5 || p.y() > s.camera.height - 0.5) continue;
    directions.push_back((CameraCentreInWorld(pose) - x).normalized());
  }
  double best = 0;
  for (std::size_t a = 0; a < directions.size(); ++a) {
    for (std::size_t b = a + 1; b < directions.size(); ++b) {
      best = std::max(best, std::acos(std::clamp(directions[a].dot(directions[b]), -1.0, 1.0)) * 180 / M_PI);
    }
  }
  return best;
}

TEST(TriangulationTest, PointsLieOnTheTrueSurfaces) {
  const Result& r = DefaultRun();
  const TriangulationSummary& s = r.summary;
  ASSERT_EQ(r.points.points_in_world.size(), s.num_points);
  ASSERT_EQ(r.points.rgb.size(), s.num_points);
  ASSERT_EQ(r.points.track_length.size(), s.num_points);
  EXPECT_EQ(s.num_views, 12u);
  EXPECT_GE(s.num_pairs, 12u * 3 / 2);
  EXPECT_LE(s.num_pairs, 12u * 3);
  EXPECT_GT(s.num_points, 2000u) << "features " << s.num_features << ", matches " << s.num_matches;
  std::vector<double> distance;
  for (const Eigen::Vector3d& p : r.points.points_in_world) distance.push_back(test::DistanceToCornerScene(p));
  const double size = GetCornerScene().size;
  // Flat discs 0.8 mm thick: the surface is well defined; 2 m across, seen
  // from 2.4 m at 280 px focal, where 0.1 px at a 5.5 degree baseline is
  // 1 cm in depth. Measured: median 5 mm, 90% 1.7 cm, 99% 5.6 cm.
  EXPECT_LT(Quantile(distance, 0.5), 0.005 * size);
  EXPECT_LT(Quantile(distance, 0.9), 0.02 * size);
  EXPECT_LT(Quantile(distance, 0.99), 0.1 * size);
  EXPECT_LE(s.median_reprojection_error_px, 0.5);
}

TEST(TriangulationTest, TracksObeyTheFilters) {
  const CornerScene& scene = GetCornerScene();
  TriangulationOptions options;
  options.min_track_length = 3;
  options.min_triangulation_angle_deg = 15;
  options.neighbours = 4;
  const Result r = Triangulate(options, Views(scene));
  const TriangulationSummary& s = r.summary;
  ASSERT_GT(s.num_points, 300u);
  EXPECT_GT(s.rejected_track_length, 0u);
  EXPECT_GT(s.rejected_angle, 0u);
  EXPECT_EQ(s.num_points + s.rejected_track_length + s.rejected_angle + s.rejected_depth + s.rejected_reprojection,
            s.num_tracks);
  std::size_t observations = 0;
  for (std::size_t k = 0; k < s.num_points; ++k) {
    EXPECT_GE(r.points.track_length[k], 3);
    EXPECT_LE(r.points.track_length[k], 12);
    observations += r.points.track_length[k];
    EXPECT_GE(LargestVisibleAngleDeg(scene, r.points.points_in_world[k]), 15.0 - 1e-9) << k;
  }
  EXPECT_EQ(observations, s.num_observations);
  std::size_t per_view = 0;
  for (std::size_t n : s.points_per_view) per_view += n;
  EXPECT_EQ(per_view, observations);
  // A wider angle keeps fewer points than the default.
  EXPECT_LT(s.num_points, DefaultRun().summary.num_points);
}

// Each point's inliers are features of distinct views within the maximum
// reprojection error of its projection: at least track_length views must
// have a feature that close (the same detector, run here).
TEST(TriangulationTest, ReprojectionThresholdBoundsTheErrors) {
  const CornerScene& scene = GetCornerScene();
  TriangulationOptions options;
  options.max_reprojection_error_px = 0.5;
  const Result r = Triangulate(options, Views(scene));
  ASSERT_GT(r.summary.num_points, 1000u);
  EXPECT_LE(r.summary.median_reprojection_error_px, 0.5);
  FeatureOptions feature_options;
  feature_options.type = FeatureType::kRootSift;
  feature_options.max_features = options.max_features;
  feature_options.sift_contrast_threshold = options.sift_contrast_threshold;
  feature_options.sift_upsample_max_width = options.sift_upsample_max_width;
  std::vector<Features> features;
  for (const Image& photo : scene.photos) features.push_back(DetectFeatures(photo, feature_options));
  std::size_t checked = 0;
  for (std::size_t k = 0; k < r.summary.num_points; k += 7, ++checked) {
    const Eigen::Vector3d& p = r.points.points_in_world[k];
    int close = 0;
    for (std::size_t v = 0; v < features.size(); ++v) {
      const Eigen::Vector3d c = scene.cam_from_world[v] * p;
      if (c.z() <= 0) continue;
      const Eigen::Vector2d px = scene.camera.Project(c);
      bool found = false;
      for (const Eigen::Vector2f& f : features[v].keypoints) found |= (f.cast<double>() - px).norm() <= 0.5 + 1e-6;
      close += found;
    }
    EXPECT_GE(close, r.points.track_length[k]) << k;
  }
  EXPECT_GT(checked, 100u);
}

TEST(TriangulationTest, ColoursAreTheSurfaceColours) {
  const Result& r = DefaultRun();
  std::vector<double> error;
  for (std::size_t k = 0; k < r.points.rgb.size(); ++k) {
    const Eigen::Vector3d truth = test::CornerSceneColour(r.points.points_in_world[k]);
    error.push_back((r.points.rgb[k].cast<double>() - truth).cwiseAbs().mean());
    for (int c = 0; c < 3; ++c) {
      EXPECT_GE(r.points.rgb[k][c], 0.f);
      EXPECT_LE(r.points.rgb[k][c], 1.f);
    }
  }
  EXPECT_LT(Quantile(error, 0.5), 0.05);
}

TEST(TriangulationTest, SameOutputForAnyThreadCount) {
  TriangulationOptions options;
  options.num_threads = 1;
  const Result one = Triangulate(options, Views(GetCornerScene()));
  const Result& two = DefaultRun();
  ASSERT_EQ(one.points.points_in_world.size(), two.points.points_in_world.size());
  for (std::size_t k = 0; k < one.points.points_in_world.size(); ++k) {
    ASSERT_EQ(one.points.points_in_world[k], two.points.points_in_world[k]) << k;
    ASSERT_EQ(one.points.rgb[k], two.points.rgb[k]) << k;
    ASSERT_EQ(one.points.track_length[k], two.points.track_length[k]) << k;
  }
  EXPECT_EQ(one.summary.num_features, two.summary.num_features);
  EXPECT_EQ(one.summary.num_matches, two.summary.num_matches);
  EXPECT_EQ(one.summary.conflicting_matches, two.summary.conflicting_matches);
  EXPECT_EQ(one.summary.num_tracks, two.summary.num_tracks);
  EXPECT_EQ(one.summary.points_per_view, two.summary.points_per_view);
  EXPECT_EQ(one.summary.median_reprojection_error_px, two.summary.median_reprojection_error_px);
}

TEST(TriangulationTest, RefinementLowersTheReprojectionError) {
  TriangulationOptions options;
  options.refine = false;
  const Result raw = Triangulate(options, Views(GetCornerScene()));
  ASSERT_GT(raw.summary.num_points, 1000u);
  EXPECT_LT(DefaultRun().summary.median_reprojection_error_px, raw.summary.median_reprojection_error_px);
}

TEST(TriangulationTest, MaskedPixelsGiveNoFeatures) {
  const CornerScene& scene = GetCornerScene();
  std::vector<TriangulationView> views = Views(scene);
  // View 5 sees nothing; the others keep only their left half.
  Image none(scene.camera.width, scene.camera.height, 1);
  Image left(scene.camera.width, scene.camera.height, 1);
  for (int y = 0; y < left.height; ++y) {
    for (int x = 0; x < left.width / 2; ++x) left.at(x, y, 0) = 1;
  }
  for (std::size_t k = 0; k < views.size(); ++k) views[k].mask = k == 5 ? &none : &left;
  const Result r = Triangulate(TriangulationOptions{}, views);
  EXPECT_EQ(r.summary.points_per_view[5], 0u);
  EXPECT_GT(r.summary.num_points, 300u);
  EXPECT_LT(r.summary.num_features, DefaultRun().summary.num_features * 2 / 3);
  // Each kept point projects into the left half of at least two views.
  for (const Eigen::Vector3d& p : r.points.points_in_world) {
    int left_half = 0;
    for (std::size_t k = 0; k < views.size(); ++k) {
      if (k == 5) continue;
      const Eigen::Vector3d c = scene.cam_from_world[k] * p;
      if (c.z() <= 0) continue;
      const Eigen::Vector2d px = scene.camera.Project(c);
      left_half += px.x() < scene.camera.width / 2 + 1.0 && px.x() > -0.5 && px.y() > -0.5 &&
                   px.y() < scene.camera.height - 0.5;
    }
    EXPECT_GE(left_half, 2);
  }
}

// ---------------------------------------------------------------------------
// Malformed input.

std::string ErrorOf(const std::vector<TriangulationView>& views, const TriangulationOptions& options = {}) {
  try {
    TriangulatePoints(views, options);
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "(no exception)";
}

TEST(TriangulationErrorsTest, NamesTheViewAndField) {
  const CornerScene& scene = GetCornerScene();
  const std::vector<TriangulationView> good = Views(scene);
  std::vector<TriangulationView> v = good;
  v[3].image = nullptr;
  EXPECT_NE(ErrorOf(v).find("view 3: image is null"), std::string::npos) << ErrorOf(v);

  v = good;
  v[2].camera = scene.camera.Scaled(160);
  EXPECT_NE(ErrorOf(v).find("view 2: image is 320x240 but the camera is 160x120"), std::string::npos) << ErrorOf(v);

  v = good;
  v[1].camera.distortion.k1 = 0.01;
  EXPECT_NE(ErrorOf(v).find("view 1: camera has distortion"), std::string::npos) << ErrorOf(v);

  v = good;
  v[4].camera.fx = 0;
  EXPECT_NE(ErrorOf(v).find("view 4: camera is invalid"), std::string::npos) << ErrorOf(v);

  Image small_mask(100, 100, 1);
  v = good;
  v[6].mask = &small_mask;
  EXPECT_NE(ErrorOf(v).find("view 6: mask is 100x100x1"), std::string::npos) << ErrorOf(v);

  Image two_channels(scene.camera.width, scene.camera.height, 2);
  v = good;
  v[7].image = &two_channels;
  EXPECT_NE(ErrorOf(v).find("view 7: image has 2 channels"), std::string::npos) << ErrorOf(v);

  v = good;
  v[8].cam_from_world.translation.x() = std::nan("");
  EXPECT_NE(ErrorOf(v).find("view 8: cam_from_world"), std::string::npos) << ErrorOf(v);

  v.assign(good.begin(), good.begin() + 1);
  EXPECT_NE(ErrorOf(v).find("at least 2 views, got 1"), std::string::npos) << ErrorOf(v);
}

TEST(TriangulationErrorsTest, NamesTheOptionAndValue) {
  const std::vector<TriangulationView> views = Views(GetCornerScene());
  struct Case {
    TriangulationOptions options;
    std::string expected;
  };
  std::vector<Case> cases(9);
  cases[0].options.neighbours = 0, cases[0].expected = "neighbours is 0";
  cases[1].options.max_features = -3, cases[1].expected = "max_features is -3";
  cases[2].options.ratio_test = 1.5, cases[2].expected = "ratio_test is 1.5";
  cases[3].options.max_reprojection_error_px = 0, cases[3].expected = "max_reprojection_error_px is 0";
  cases[4].options.min_triangulation_angle_deg = 95, cases[4].expected = "min_triangulation_angle_deg is 95";
  cases[5].options.min_track_length = 1, cases[5].expected = "min_track_length is 1";
  cases[6].options.num_threads = -1, cases[6].expected = "num_threads is -1";
  cases[7].options.max_epipolar_error_px = -1, cases[7].expected = "max_epipolar_error_px is -1";
  cases[8].options.sift_contrast_threshold = 0, cases[8].expected = "sift_contrast_threshold is 0";
  for (const Case& c : cases) {
    EXPECT_FALSE(c.options.Validate().empty()) << c.expected;
    const std::string error = ErrorOf(views, c.options);
    EXPECT_NE(error.find("TriangulationOptions::" + c.expected), std::string::npos) << error;
  }
  EXPECT_EQ(TriangulationOptions{}.Validate(), "");
}

}  // namespace
}  // namespace ugs
