// End-to-end tests of the Localizer on a small built-in scene: the query
// photos are renders of the clean map, so the ground truth is exact.
#include "ugs/localizer.h"

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

#include "small_scene.h"
#include "ugs/localize/particles.h"

namespace ugs {
namespace {

using namespace test;  // the shared small scene, Photo, CentreError, AngleDeg

LocalizeOptions Quick(const std::string& name) {
  LocalizeOptions o = NamedLocalizeConfig(name);
  if (o.num_particles > 4) o.num_particles = 4;
  return o;
}

// The wall-clock stages (prepare, appearance_row, iteration_N, verify,
// photometric) run one after another inside "total", the last entry, which
// the call's own wall time bounds; every CPU stage (summed over particles,
// so it may exceed the wall time with threads) is reported.
void ExpectStageTimesAddUp(const LocalizeResult& r, double wall_ms, const std::string& name) {
  ASSERT_FALSE(r.stage_times.empty()) << name;
  EXPECT_EQ(r.stage_times.back().stage, "total") << name;
  const double total = r.stage_times.back().ms;
  EXPECT_GT(total, 0.0) << name;
  EXPECT_LE(total, wall_ms) << name;
  double sequential = 0.0;
  int iterations = 0;
  for (const StageTime& s : r.stage_times) {
    EXPECT_GE(s.ms, 0.0) << name << " " << s.stage;
    const bool wall = s.stage == "prepare" || s.stage == "appearance_row" || s.stage == "verify" ||
                      s.stage == "photometric" || s.stage.rfind("iteration_", 0) == 0;
    if (wall) sequential += s.ms;
    iterations += s.stage.rfind("iteration_", 0) == 0;
  }
  EXPECT_GT(iterations, 0) << name;
  EXPECT_LE(sequential, total * (1 + 1e-9)) << name;
  for (const char* stage : {"prepare", "render", "match", "lift", "pnp", "score"})
    EXPECT_TRUE(std::any_of(r.stage_times.begin(), r.stage_times.end(),
                            [&](const StageTime& s) { return s.stage == stage; }))
        << name << " " << stage;
}

TEST(Localizer, RefinesAPriorOnTheBuiltInScene) {
  const SmallScene& f = GetSmallScene();
  const Rigid3d truth = f.scene.query_views.images[1].cam_from_world;
  const Image photo = Photo(f, truth);
  const Rigid3d prior = PerturbPose(truth, 0.05, 1.5, PerturbationFrame::kCameraCentre, 11);
  ASSERT_GT(CentreError(prior, truth), 0.02);
  for (const std::string name : {"default", "gscpr", "ugs-release"}) {
    const auto start = std::chrono::steady_clock::now();
    const LocalizeResult r = f.localizer->Refine(photo, f.camera, {prior}, Quick(name));
    const double wall_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
    EXPECT_EQ(r.status, QueryStatus::kOk) << name << ": " << r.reason;
    ExpectStageTimesAddUp(r, wall_ms, name);
    // Measured worst of the three configs: 0.84 mm / 0.024 deg (gscpr).
    EXPECT_LT(CentreError(r.cam_from_world, truth), 0.003) << name;
    EXPECT_LT(AngleDeg(r.cam_from_world, truth), 0.1) << name;
    EXPECT_GT(r.num_inliers, 30) << name;
    EXPECT_TRUE(r.covariance_valid) << name;
    EXPECT_EQ(r.pose_source, PoseSource::kPnp) << name;
    EXPECT_FALSE(r.particles.empty());
  }
}

// keep_correspondences returns the final particle's correspondences in the
// query's own pixels: as many inliers as the result counts, each of them
// reprojecting through the final pose (the best particle's PnP pose) within
// the PnP threshold, scaled from the working width to the query's.
TEST(Localizer, KeptCorrespondencesAreTheFinalPnpsInQueryPixels) {
  const SmallScene& f = GetSmallScene();
  const Rigid3d truth = f.scene.query_views.images[3].cam_from_world;
  const Rigid3d prior = PerturbPose(truth, 0.03, 1.0, PerturbationFrame::kCameraCentre, 5);
  LocalizeOptions o = Quick("default");
  EXPECT_TRUE(f.localizer->Refine(Photo(f, truth), f.camera, {prior}, o).correspondences.empty());
  o.keep_correspondences = true;
  const LocalizeResult r = f.localizer->Refine(Photo(f, truth), f.camera, {prior}, o);
  ASSERT_EQ(r.pose_source, PoseSource::kPnp) << r.reason;
  ASSERT_FALSE(r.correspondences.empty());
  const int inliers = int(std::count_if(r.correspondences.begin(), r.correspondences.end(),
                                        [](const ResultCorrespondence& c) { return c.inlier; }));
  EXPECT_EQ(inliers, r.num_inliers);
  const double px = o.max_reprojection_error * f.camera.width / WorkingWidth(o.iterations.back(), f.camera.width,
                                                                            f.camera.height);
  for (const ResultCorrespondence& c : r.correspondences) {
    if (!c.inlier) continue;
    const Eigen::Vector3d x = r.cam_from_world * c.point3D_in_world;
    const Eigen::Vector2d projected(f.camera.fx * x.x() / x.z() + f.camera.cx, f.camera.fy * x.y() / x.z() + f.camera.cy);
    EXPECT_LT((projected - c.point2D).norm(), 1.5 * px);
  }
}

// A photo taken through a lens: the render warped by k1, k2, p1, p2 (each
// distorted pixel samples the render where its undistorted ray lands) and
// given with that distortion localizes as the undistorted photo does; the
// localizer undistorts it per working level.
TEST(Localizer, DistortedPhotoWithItsDistortionLocalizesLikeTheUndistortedOne) {
  const SmallScene& f = GetSmallScene();
  const Rigid3d truth = f.scene.query_views.images[2].cam_from_world;
  const Image photo = Photo(f, truth);
  PinholeCamera lens = f.camera;
  lens.distortion.k1 = 0.08;
  lens.distortion.k2 = -0.05;
  lens.distortion.p1 = 0.001;
  lens.distortion.p2 = -0.0008;
  Image distorted(photo.width, photo.height, photo.channels);
  for (int y = 0; y < photo.height; ++y)
    for (int x = 0; x < photo.width; ++x) {
      const Eigen::Vector2d ray = lens.Undistort(Eigen::Vector2d((x - lens.cx) / lens.fx, (y - lens.cy) / lens.fy));
      const double u = std::clamp(lens.fx * ray.x() + lens.cx, 0.0, photo.width - 1.001);
      const double v = std::clamp(lens.fy * ray.y() + lens.cy, 0.0, photo.height - 1.001);
      const int x0 = int(u), y0 = int(v);
      const double a = u - x0, b = v - y0;
      for (int c = 0; c < photo.channels; ++c)
        distorted.at(x, y, c) = float((1 - a) * (1 - b) * photo.at(x0, y0, c) + a * (1 - b) * photo.at(x0 + 1, y0, c) +
                                      (1 - a) * b * photo.at(x0, y0 + 1, c) + a * b * photo.at(x0 + 1, y0 + 1, c));
    }
  // The lens moves the corners by pixels: the photo is not the render.
  double moved = 0;
  for (std::size_t e = 0; e < photo.data.size(); ++e) moved += std::abs(photo.data[e] - distorted.data[e]);
  ASSERT_GT(moved / photo.data.size(), 0.01);

  const Rigid3d prior = PerturbPose(truth, 0.04, 1.0, PerturbationFrame::kCameraCentre, 5);
  const LocalizeResult plain = f.localizer->Refine(photo, f.camera, {prior}, Quick("default"));
  const LocalizeResult through_lens = f.localizer->Refine(distorted, lens, {prior}, Quick("default"));
  ASSERT_EQ(plain.status, QueryStatus::kOk) << plain.reason;
  ASSERT_EQ(through_lens.status, QueryStatus::kOk) << through_lens.reason;
  EXPECT_LT(CentreError(through_lens.cam_from_world, truth), 0.0005);  // measured 0.12 mm
  EXPECT_LT(AngleDeg(through_lens.cam_from_world, truth), 0.02);         // measured 0.005 deg
  EXPECT_LT(CentreError(through_lens.cam_from_world, truth), 2 * CentreError(plain.cam_from_world, truth) + 0.002);
}

TEST(Localizer, IsDeterministicAcrossRunsAndThreadCounts) {
  const SmallScene& f = GetSmallScene();
  const Rigid3d truth = f.scene.query_views.images[2].cam_from_world;
  const Image photo = Photo(f, truth);
  const Rigid3d prior = PerturbPose(truth, 0.04, 1.0, PerturbationFrame::kCameraCentre, 5);
  LocalizeOptions o = Quick("default");
  o.seed = 9;
  o.num_threads = 1;
  const LocalizeResult a = f.localizer->Refine(photo, f.camera, {prior}, o);
  o.num_threads = 2;
  const LocalizeResult b = f.localizer->Refine(photo, f.camera, {prior}, o);
  EXPECT_EQ(a.cam_from_world.translation, b.cam_from_world.translation);
  EXPECT_EQ(a.cam_from_world.rotation.coeffs(), b.cam_from_world.rotation.coeffs());
  EXPECT_EQ(a.num_inliers, b.num_inliers);
  ASSERT_EQ(a.particles.size(), b.particles.size());
  for (std::size_t i = 0; i < a.particles.size(); ++i) EXPECT_EQ(a.particles[i].score, b.particles[i].score);
}

TEST(Localizer, SeveralPriorsSeedTheParticles) {
  const SmallScene& f = GetSmallScene();
  const Rigid3d truth = f.scene.query_views.images[3].cam_from_world;
  const Image photo = Photo(f, truth);
  // One hopeless prior (the camera turned around) and one good one.
  const Rigid3d turned(Eigen::Quaterniond(Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitY())) * truth.rotation,
                       Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitY()) * truth.translation);
  const Rigid3d good = PerturbPose(truth, 0.03, 1.0, PerturbationFrame::kCameraCentre, 3);
  const LocalizeResult r = f.localizer->Refine(photo, f.camera, {turned, good}, Quick("default"));
  EXPECT_EQ(r.status, QueryStatus::kOk) << r.reason;
  EXPECT_EQ(r.prior_index, 1);
  EXPECT_LT(CentreError(r.cam_from_world, truth), 0.0005);  // measured 0.098 mm
}

TEST(Localizer, BadInputFailsWithAReasonAndKeepsThePrior) {
  const SmallScene& f = GetSmallScene();
  const Rigid3d truth = f.scene.query_views.images[1].cam_from_world;
  const Image photo = Photo(f, truth);
  const Rigid3d prior = PerturbPose(truth, 0.05, 1.5, PerturbationFrame::kCameraCentre, 11);
  const LocalizeOptions o = Quick("default");

  // Textureless query: nothing to match.
  Image grey(photo.width, photo.height, 3);
  std::fill(grey.data.begin(), grey.data.end(), 0.5f);
  LocalizeResult r = f.localizer->Refine(grey, f.camera, {prior}, o);
  EXPECT_NE(r.status, QueryStatus::kOk);
  EXPECT_FALSE(r.reason.empty());
  EXPECT_LT(CentreError(r.cam_from_world, prior), 1e-12) << "a hopeless query returns its prior";

  // A prior outside the map, looking away from it.
  const Rigid3d outside = CamFromWorldLookingAt({40, 0, 1.5}, {80, 0, 1.5}, {0, 0, 1});
  r = f.localizer->Refine(photo, f.camera, {outside}, o);
  EXPECT_EQ(r.status, QueryStatus::kFailed);
  EXPECT_NE(r.reason.find("renders almost nothing"), std::string::npos) << r.reason;

  // NaN and zero quaternions in the priors.
  Rigid3d nan_prior = prior;
  nan_prior.rotation.coeffs() << NAN, 0, 0, 1;
  Rigid3d zero_prior = prior;
  zero_prior.rotation.coeffs().setZero();
  r = f.localizer->Refine(photo, f.camera, {nan_prior, zero_prior}, o);
  EXPECT_EQ(r.status, QueryStatus::kFailed);
  EXPECT_NE(r.reason.find("no usable pose prior"), std::string::npos) << r.reason;
  // A non-unit but valid quaternion is normalised and used.
  Rigid3d scaled_prior = prior;
  scaled_prior.rotation.coeffs() *= 3.0;
  r = f.localizer->Refine(photo, f.camera, {scaled_prior}, o);
  EXPECT_EQ(r.status, QueryStatus::kOk) << r.reason;

  // No prior; intrinsics that do not match the image; an empty image.
  r = f.localizer->Refine(photo, f.camera, {}, o);
  EXPECT_EQ(r.status, QueryStatus::kFailed);
  PinholeCamera wrong = f.camera;
  wrong.width += 16;
  r = f.localizer->Refine(photo, wrong, {prior}, o);
  EXPECT_EQ(r.status, QueryStatus::kFailed);
  EXPECT_NE(r.reason.find("do not match"), std::string::npos) << r.reason;
  r = f.localizer->Refine(Image(), f.camera, {prior}, o);
  EXPECT_EQ(r.status, QueryStatus::kFailed);

  // Invalid options are a programming error: they throw.
  LocalizeOptions bad = o;
  bad.num_particles = 0;
  EXPECT_THROW(f.localizer->Refine(photo, f.camera, {prior}, bad), std::invalid_argument);
}

// A pose without `ok` evidence is returned only where the photo's features
// support it more than the prior (verify_low_confidence). Here every result
// falls short of `ok` (the inlier bar is out of reach): the PnP pose, right
// on the clean map, is kept with its support in the reason; asked for more
// support than any pose has, the query fails with the prior; without the
// check the unverified pose comes back.
TEST(Localizer, PosesWithoutOkEvidenceMustBeBetterSupportedThanThePrior) {
  const SmallScene& f = GetSmallScene();
  const Rigid3d truth = f.scene.query_views.images[1].cam_from_world;
  const Rigid3d prior = PerturbPose(truth, 0.05, 1.5, PerturbationFrame::kCameraCentre, 11);
  LocalizeOptions o = Quick("default");
  o.ok_min_inliers = 1000000;
  o.photometric_fallback = false;
  LocalizeResult r = f.localizer->Refine(Photo(f, truth), f.camera, {prior}, o);
  EXPECT_EQ(r.status, QueryStatus::kLowConfidence);
  EXPECT_EQ(r.pose_source, PoseSource::kPnp);
  EXPECT_LT(CentreError(r.cam_from_world, truth), 0.0003);  // measured 0.075 mm
  EXPECT_NE(r.reason.find("support (matches within 2 px at 512 px): prior"), std::string::npos) << r.reason;
  EXPECT_TRUE(std::any_of(r.stage_times.begin(), r.stage_times.end(),
                          [](const StageTime& s) { return s.stage == "verify"; }));

  o.min_support = 1000000;
  r = f.localizer->Refine(Photo(f, truth), f.camera, {prior}, o);
  EXPECT_EQ(r.status, QueryStatus::kFailed);
  EXPECT_EQ(r.pose_source, PoseSource::kPrior);
  EXPECT_LT(CentreError(r.cam_from_world, prior), 1e-12);
  EXPECT_FALSE(r.covariance_valid);
  EXPECT_NE(r.reason.find("the prior is returned"), std::string::npos) << r.reason;

  o.verify_low_confidence = false;
  r = f.localizer->Refine(Photo(f, truth), f.camera, {prior}, o);
  EXPECT_EQ(r.status, QueryStatus::kLowConfidence);
  EXPECT_EQ(r.pose_source, PoseSource::kPnp);
  EXPECT_EQ(r.reason.find("support"), std::string::npos) << r.reason;

  o = Quick("default");
  o.min_support = -1;
  EXPECT_NE(o.Validate().find("min_support"), std::string::npos);
  o = Quick("default");
  o.support_width = 4;
  EXPECT_NE(o.Validate().find("support_width"), std::string::npos);
}

// The reported covariance is the PnP's times covariance_inflation *
// exp(slope (1 - render_zncc)): the same pose, its covariance scaled, and the
// ok bounds read the inflated one.
TEST(Localizer, CovarianceInflationScalesTheReportedCovariance) {
  const SmallScene& f = GetSmallScene();
  const Rigid3d truth = f.scene.query_views.images[2].cam_from_world;
  const Rigid3d prior = PerturbPose(truth, 0.03, 1.0, PerturbationFrame::kCameraCentre, 3);
  LocalizeOptions o = Quick("default");
  o.seed = 4;
  o.covariance_inflation = 1;
  o.covariance_inflation_zncc_slope = 0;
  const LocalizeResult plain = f.localizer->Refine(Photo(f, truth), f.camera, {prior}, o);
  ASSERT_EQ(plain.status, QueryStatus::kOk) << plain.reason;
  ASSERT_TRUE(plain.covariance_valid);
  // The photo is a render of the clean scene, the map its imperfect copy.
  EXPECT_GT(plain.render_zncc, 0.8);
  EXPECT_LE(plain.render_zncc, 1.0);
  o.covariance_inflation = 9;
  const LocalizeResult inflated = f.localizer->Refine(Photo(f, truth), f.camera, {prior}, o);
  ASSERT_TRUE(inflated.covariance_valid);
  EXPECT_EQ(inflated.cam_from_world.translation, plain.cam_from_world.translation);
  EXPECT_LT((inflated.covariance - 9 * plain.covariance).norm(), 1e-12 * plain.covariance.norm());
  o.covariance_inflation = 1;
  o.covariance_inflation_zncc_slope = 10;
  const LocalizeResult by_zncc = f.localizer->Refine(Photo(f, truth), f.camera, {prior}, o);
  EXPECT_EQ(by_zncc.render_zncc, plain.render_zncc);
  const double factor = std::exp(10 * (1 - plain.render_zncc));
  EXPECT_LT((by_zncc.covariance - factor * plain.covariance).norm(), 1e-12 * factor * plain.covariance.norm());
  o.covariance_inflation_zncc_slope = 0;
  o.covariance_inflation = 9;
  // A centre sigma bound between the two sigmas: ok only without inflation.
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> centre(plain.covariance.bottomRightCorner<3, 3>());
  const double sigma = std::sqrt(centre.eigenvalues().maxCoeff());
  o.ok_max_centre_sigma = 2 * sigma;
  const LocalizeResult bounded = f.localizer->Refine(Photo(f, truth), f.camera, {prior}, o);
  EXPECT_NE(bounded.status, QueryStatus::kOk);
  EXPECT_NE(bounded.reason.find("camera centre sigma"), std::string::npos) << bounded.reason;
  o.covariance_inflation = 1;
  EXPECT_EQ(f.localizer->Refine(Photo(f, truth), f.camera, {prior}, o).status, QueryStatus::kOk);
  o.covariance_inflation = 0;
  EXPECT_NE(o.Validate().find("covariance_inflation"), std::string::npos);
  o.covariance_inflation = 1;
  o.covariance_inflation_zncc_slope = -1;
  EXPECT_NE(o.Validate().find("covariance_inflation_zncc_slope"), std::string::npos);
}

// Each iteration may have its own particle count (the default: 8, then 2);
// SetParticles gives every iteration the same.
TEST(Localizer, IterationsHaveTheirOwnParticleCounts) {
  const SmallScene& f = GetSmallScene();
  const Rigid3d truth = f.scene.query_views.images[1].cam_from_world;
  const Rigid3d prior = PerturbPose(truth, 0.03, 1.0, PerturbationFrame::kCameraCentre, 8);
  LocalizeOptions o = NamedLocalizeConfig("default");
  ASSERT_EQ(o.iterations.size(), 2u);
  EXPECT_EQ(o.iterations[1].num_particles, 2);
  const auto count_in = [](const LocalizeResult& r, int iteration) {
    return std::count_if(r.particles.begin(), r.particles.end(),
                         [&](const ParticleTrace& p) { return p.iteration == iteration; });
  };
  LocalizeResult r = f.localizer->Refine(Photo(f, truth), f.camera, {prior}, o);
  EXPECT_EQ(r.status, QueryStatus::kOk) << r.reason;
  EXPECT_EQ(count_in(r, 0), 8);
  EXPECT_EQ(count_in(r, 1), 2);
  SetParticles(3, &o);
  r = f.localizer->Refine(Photo(f, truth), f.camera, {prior}, o);
  EXPECT_EQ(count_in(r, 0), 3);
  EXPECT_EQ(count_in(r, 1), 3);
  // The first iteration still has one particle per prior.
  o.iterations[0].num_particles = 1;
  r = f.localizer->Refine(Photo(f, truth), f.camera, {prior, prior, prior}, o);
  EXPECT_EQ(count_in(r, 0), 3);
  o.iterations[1].num_particles = -1;
  EXPECT_NE(o.Validate().find("iterations[1].num_particles"), std::string::npos);
}

TEST(LocalizeOptions, NamedConfigsAreValid) {
  for (const std::string& name : LocalizeConfigNames()) {
    const LocalizeOptions o = NamedLocalizeConfig(name);
    EXPECT_EQ(o.Validate(), "") << name;
  }
  EXPECT_EQ(NamedLocalizeConfig("gscpr").num_particles, 1);
  EXPECT_EQ(NamedLocalizeConfig("gscpr-iter").iterations.size(), 2u);
  EXPECT_EQ(NamedLocalizeConfig("gscpr-iter", 3).iterations.size(), 3u);
  EXPECT_EQ(NamedLocalizeConfig("ugs-paper").iterations.size(), 2u);
  EXPECT_EQ(NamedLocalizeConfig("ugs-paper").iterations[1].width, 512);
  EXPECT_THROW(NamedLocalizeConfig("fast"), std::invalid_argument);
  LocalizeOptions o = NamedLocalizeConfig("default");
  o.iterations[0].translation_range = -1;
  EXPECT_NE(o.Validate().find("translation_range"), std::string::npos);
  o = NamedLocalizeConfig("default");
  EXPECT_TRUE(o.photometric_fallback);
  EXPECT_FALSE(NamedLocalizeConfig("gscpr").photometric_fallback);
  o.photometric.max_rotation_deg = 0;
  EXPECT_NE(o.Validate().find("photometric: max_rotation_deg"), std::string::npos) << o.Validate();
}

// A map in units other than metres: distances scale, angles and pixels do not.
TEST(LocalizeOptions, DistancesScaleToMapUnits) {
  const LocalizeOptions metric = NamedLocalizeConfig("default");
  LocalizeOptions o = metric;
  ScaleDistancesToMapUnits(4.0, &o);
  ASSERT_EQ(o.iterations.size(), metric.iterations.size());
  for (std::size_t i = 0; i < o.iterations.size(); ++i) {
    EXPECT_DOUBLE_EQ(o.iterations[i].translation_range, 4 * metric.iterations[i].translation_range);
    EXPECT_DOUBLE_EQ(o.iterations[i].rotation_range_deg, metric.iterations[i].rotation_range_deg);
    EXPECT_EQ(o.iterations[i].width, metric.iterations[i].width);
  }
  EXPECT_DOUBLE_EQ(o.ok_max_centre_sigma, 4 * metric.ok_max_centre_sigma);
  EXPECT_DOUBLE_EQ(o.ok_max_rotation_sigma_deg, metric.ok_max_rotation_sigma_deg);
  EXPECT_DOUBLE_EQ(o.photometric.search_translation, 4 * metric.photometric.search_translation);
  EXPECT_DOUBLE_EQ(o.photometric.max_translation, 4 * metric.photometric.max_translation);
  EXPECT_DOUBLE_EQ(o.photometric.search_rotation_deg, metric.photometric.search_rotation_deg);
  EXPECT_DOUBLE_EQ(o.render.near_plane, 4 * metric.render.near_plane);
  EXPECT_DOUBLE_EQ(o.max_reprojection_error, metric.max_reprojection_error);
  EXPECT_EQ(o.Validate(), "");
  for (double bad : {0.0, -1.0, std::numeric_limits<double>::infinity(), std::nan("")})
    EXPECT_THROW(ScaleDistancesToMapUnits(bad, &o), std::invalid_argument) << bad;
}

// Working sizes by pixel count: a 4:3 query at the width asked for, a
// portrait one at about the same number of pixels, never above the query.
TEST(LocalizeOptions, WorkingWidthKeepsThePixelCount) {
  IterationOptions it;
  it.width = 256;
  EXPECT_EQ(WorkingWidth(it, 640, 480), 256);
  EXPECT_EQ(WorkingWidth(it, 1080, 1920), 166);  // sqrt(256 * 192 * 9 / 16) = 166.3
  EXPECT_EQ(WorkingWidth(it, 1920, 1080), 296);  // sqrt(256 * 192 * 16 / 9) = 295.6
  EXPECT_EQ(WorkingWidth(it, 200, 150), 200);    // not above the query
  it.width = 512;
  EXPECT_EQ(WorkingWidth(it, 640, 480), 512);
  EXPECT_EQ(WorkingWidth(it, 1080, 1920), 333);  // sqrt(512 * 384 * 9 / 16) = 332.6
  it.width = 0;
  EXPECT_EQ(WorkingWidth(it, 1080, 1920), 1080);
}

}  // namespace
}  // namespace ugs
