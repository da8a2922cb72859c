// Appearance adaptation, and the image comparisons that rank poses (the
// photometric alignment's ZNCC, the particles' SSIM) under an exposure and
// white-balance change between the photo and the map: a photo of the small
// built-in scene's clean map, re-exposed.
#include "ugs/localize/appearance.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "small_scene.h"
#include "ugs/localize/particles.h"
#include "ugs/localize/photometric_alignment.h"
#include "ugs/localize/ssim.h"
#include "ugs/localizer.h"

namespace ugs {
namespace {

using namespace test;  // the shared small scene, Photo, CentreError, AngleDeg

// Another exposure and white balance: out = clamp(gain_c * in^gamma + offset_c).
Image Reexposed(const Image& image, std::array<double, 3> gain, std::array<double, 3> offset, double gamma = 1.0) {
  Image out = image;
  for (std::size_t i = 0; i < out.data.size(); ++i) {
    const int c = int(i % 3);
    out.data[i] = float(std::clamp(gain[c] * std::pow(double(out.data[i]), gamma) + offset[c], 0.0, 1.0));
  }
  return out;
}

Image RenderImage(const RenderResult& r) {
  Image image(r.width, r.height, 3);
  image.data = r.rgb;
  return image;
}

// A warm, dark photo: red kept, blue halved, lifted blacks.
constexpr std::array<double, 3> kGain{0.8, 0.65, 0.45}, kOffset{0.06, 0.05, 0.08};

TEST(Appearance, RecoversGainAndOffsetDespiteMisalignmentAndOutliers) {
  const SmallScene& s = GetSmallScene();
  const Rigid3d truth = s.scene.query_views.images[1].cam_from_world;
  const RenderResult render = Render(s.scene.clean, s.camera, truth);
  // The photo: the scene shifted by 3 px (a start pose a little off),
  // re-exposed, with 10 % of its pixels replaced by noise (what the map lacks).
  Image photo = Photo(s, truth);
  Image shifted = photo;
  for (int y = 0; y < photo.height; ++y)
    for (int x = 0; x < photo.width; ++x)
      for (int c = 0; c < 3; ++c) shifted.at(x, y, c) = photo.at(std::min(x + 3, photo.width - 1), y, c);
  photo = Reexposed(shifted, kGain, kOffset);
  std::mt19937 rng(4);
  std::uniform_real_distribution<float> unit(0.f, 1.f);
  for (int k = 0; k < photo.width * photo.height / 10; ++k) {
    const int x = int(rng() % photo.width), y = int(rng() % photo.height);
    for (int c = 0; c < 3; ++c) photo.at(x, y, c) = unit(rng);
  }
  const AppearanceFit fit = FitAppearance(photo, RenderImage(render), render.alpha, {});
  ASSERT_TRUE(fit.valid);
  EXPECT_GT(fit.num_pixels, photo.width * photo.height / 8);
  for (int c = 0; c < 3; ++c) {
    // Measured: within 0.0015 of the gains and 0.001 of the offsets.
    EXPECT_NEAR(fit.gain[c], kGain[c], 0.01) << "channel " << c;
    EXPECT_NEAR(fit.offset[c], kOffset[c], 0.005) << "channel " << c;
  }
  // The quantiles alone are pulled by the noise pixels (measured: offsets
  // 0.05 off): the reweighted refinement is what leaves them out.
  AppearanceOptions quantiles_only;
  quantiles_only.refinement_iterations = 0;
  const AppearanceFit rough = FitAppearance(photo, RenderImage(render), render.alpha, quantiles_only);
  double worst_offset = 0;
  for (int c = 0; c < 3; ++c) worst_offset = std::max(worst_offset, std::abs(rough.offset[c] - kOffset[c]));
  EXPECT_GT(worst_offset, 0.02);
  // Applied, the render looks like the re-exposed clean photo.
  const Image adapted = ApplyAppearance(fit, RenderImage(render));
  const Image target = Reexposed(Photo(s, truth), kGain, kOffset);
  double before = 0, after = 0;
  for (std::size_t i = 0; i < target.data.size(); ++i) {
    before += std::abs(render.rgb[i] - target.data[i]);
    after += std::abs(adapted.data[i] - target.data[i]);
  }
  EXPECT_LT(after, 0.2 * before);
}

TEST(Appearance, GreyPhotoFitsOneLineOnTheRendersGrey) {
  const SmallScene& s = GetSmallScene();
  const Rigid3d truth = s.scene.query_views.images[2].cam_from_world;
  const RenderResult render = Render(s.scene.clean, s.camera, truth);
  Image grey(render.width, render.height, 1);
  for (std::size_t i = 0; i < grey.data.size(); ++i)
    grey.data[i] = float(std::clamp(
        0.5 * (0.299 * render.rgb[3 * i] + 0.587 * render.rgb[3 * i + 1] + 0.114 * render.rgb[3 * i + 2]) + 0.1,
        0.0, 1.0));
  const AppearanceFit fit = FitAppearance(grey, RenderImage(render), render.alpha, {});
  ASSERT_TRUE(fit.valid);
  for (int c = 0; c < 3; ++c) {
    EXPECT_NEAR(fit.gain[c], 0.5, 0.01);
    EXPECT_NEAR(fit.offset[c], 0.1, 0.005);
  }
}

// The ZNCC the covariance's inflation reads: 1 for the render itself and for
// any gain and offset of it, lower for a render at another pose, -2 without
// coverage.
TEST(Appearance, CoveredZnccIgnoresGainAndOffsetAndFallsWithMisalignment) {
  const SmallScene& s = GetSmallScene();
  const Rigid3d& pose = s.scene.query_views.images[0].cam_from_world;
  const RenderResult render = Render(s.scene.clean, s.camera, pose);
  const Image image = RenderImage(render);
  EXPECT_NEAR(CoveredZncc(image, image, render.alpha, 0.5), 1.0, 1e-9);
  Image linear = image;
  for (float& v : linear.data) v = 0.5f * v + 0.1f;
  EXPECT_NEAR(CoveredZncc(linear, image, render.alpha, 0.5), 1.0, 1e-6);
  const Image moved = RenderImage(Render(s.scene.clean, s.camera, PerturbPose(pose, 0.05, 3.0,
                                                                              PerturbationFrame::kCameraCentre, 3)));
  const double off = CoveredZncc(moved, image, render.alpha, 0.5);
  EXPECT_LT(off, 0.98);
  EXPECT_GT(off, -1.0);
  EXPECT_EQ(CoveredZncc(image, image, std::vector<float>(render.alpha.size(), 0.f), 0.5), -2.0);
  EXPECT_THROW(CoveredZncc(Image(4, 4, 3), image, render.alpha, 0.5), std::invalid_argument);
}

TEST(Appearance, TooLittleCoverageOrBadInputLeavesTheRenderAlone) {
  const SmallScene& s = GetSmallScene();
  const RenderResult render = Render(s.scene.clean, s.camera, s.scene.query_views.images[0].cam_from_world);
  const Image image = RenderImage(render);
  std::vector<float> empty_alpha(render.alpha.size(), 0.f);
  const AppearanceFit none = FitAppearance(image, image, empty_alpha, {});
  EXPECT_FALSE(none.valid);
  EXPECT_EQ(ApplyAppearance(none, image).data, image.data);

  EXPECT_THROW(FitAppearance(Image(4, 4, 3), image, render.alpha, {}), std::invalid_argument);
  EXPECT_EQ(MeanAbsoluteDifference(image, image, render.alpha, 0.5), 0.0);
  EXPECT_TRUE(std::isinf(MeanAbsoluteDifference(image, image, empty_alpha, 0.5)));
  Image brighter = image;
  for (float& v : brighter.data) v = std::min(1.f, v + 0.01f);
  EXPECT_NEAR(MeanAbsoluteDifference(brighter, image, render.alpha, 0.0), 0.01, 0.002);
  EXPECT_THROW(MeanAbsoluteDifference(Image(4, 4, 3), image, render.alpha, 0.5), std::invalid_argument);
  EXPECT_THROW(FitAppearance(image, image, std::vector<float>(3), {}), std::invalid_argument);
  AppearanceOptions bad;
  bad.low_quantile = 0.9;
  bad.high_quantile = 0.1;
  EXPECT_NE(bad.Validate().find("quantile"), std::string::npos);
  EXPECT_THROW(FitAppearance(image, image, render.alpha, bad), std::invalid_argument);
  bad = {};
  bad.max_gain = 0.5;
  EXPECT_NE(bad.Validate().find("max_gain"), std::string::npos);
  LocalizeOptions options = NamedLocalizeConfig("default");
  options.appearance.num_quantiles = 1;
  EXPECT_NE(options.Validate().find("appearance: num_quantiles"), std::string::npos) << options.Validate();
  EXPECT_EQ(ParseAppearanceUse("both"), AppearanceUse::kBoth);
  EXPECT_THROW(ParseAppearanceUse("sometimes"), std::invalid_argument);
}

// Where the photo's exposure differs from the map's, the two image scores
// the localizer ranks poses by still put the true pose first: the ZNCC of the
// photometric alignment (gain and offset fitted inside it) and the SSIM of a
// render adapted to the photo. Unadapted, SSIM at the truth falls far below 1.
TEST(Appearance, ZnccAndAdaptedSsimRankPosesUnderAnExposureChange) {
  const SmallScene& s = GetSmallScene();
  MapRenderer renderer;
  for (int view : {0, 3}) {
    const Rigid3d truth = s.scene.query_views.images[view].cam_from_world;
    const Image photo = Reexposed(Photo(s, truth), kGain, kOffset, 1.2);
    std::vector<Rigid3d> poses = {truth};
    for (int k = 0; k < 6; ++k)
      poses.push_back(PerturbPose(truth, 0.01 * (1 + k % 3), 0.3 * (1 + k / 3), PerturbationFrame::kCameraCentre,
                                  100 * view + k));
    std::vector<double> zncc, ssim;
    double ssim_truth_unadapted = 0;
    for (std::size_t p = 0; p < poses.size(); ++p) {
      PhotometricAlignmentOptions o;
      o.search_candidates = 0;
      o.max_iterations_per_level = 1;
      const PhotometricAlignmentSummary a = AlignPhotometric(renderer, s.scene.clean, s.camera, photo, poses[p], o);
      zncc.push_back(a.initial_zncc);
      const RenderResult r = Render(s.scene.clean, s.camera, poses[p]);
      const Image adapted = ApplyAppearance(FitAppearance(photo, RenderImage(r), r.alpha, {}), RenderImage(r));
      ssim.push_back(MeanSsim(photo, adapted));
      if (p == 0) ssim_truth_unadapted = MeanSsim(photo, RenderImage(r));
    }
    for (std::size_t p = 1; p < poses.size(); ++p) {
      EXPECT_GT(zncc[0], zncc[p]) << "view " << view << ", pose " << p;
      EXPECT_GT(ssim[0], ssim[p]) << "view " << view << ", pose " << p;
    }
    EXPECT_GT(zncc[0], 0.95);
    EXPECT_GT(ssim[0], 0.9);
    // Measured: 0.91 unadapted, 0.999 adapted.
    EXPECT_LT(ssim_truth_unadapted, ssim[0] - 0.05) << "the exposure change should cost unadapted SSIM";
  }
}

// The photometric alignment converges on the re-exposed photo as it does on
// the photo itself (its gain/offset fit absorbs the exposure).
TEST(Appearance, PhotometricAlignmentConvergesOnAReexposedPhoto) {
  const SmallScene& s = GetSmallScene();
  MapRenderer renderer;
  const Rigid3d truth = s.scene.query_views.images[1].cam_from_world;
  const Image photo = Reexposed(Photo(s, truth), kGain, kOffset, 1.2);
  const Rigid3d start = PerturbPose(truth, 0.04, 1.5, PerturbationFrame::kCameraCentre, 8);
  PhotometricAlignmentOptions o;
  o.search_candidates = 0;
  const PhotometricAlignmentSummary r = AlignPhotometric(renderer, s.scene.clean, s.camera, photo, start, o);
  ASSERT_TRUE(r.success) << r.failure_reason;
  EXPECT_LT(CentreError(r.cam_from_world, truth), 0.005);
  EXPECT_LT(AngleDeg(r.cam_from_world, truth), 0.2);
}

// End to end: the SSIM-scored configuration localizes the re-exposed photo
// with adaptation as well as the original photo without it.
TEST(Appearance, SsimScoredLocalizationHoldsUnderAnExposureChange) {
  const SmallScene& s = GetSmallScene();
  LocalizeOptions options = NamedLocalizeConfig("ugs-release");
  options.seed = 3;
  options.appearance_use = AppearanceUse::kBoth;
  for (int view : {0, 2}) {
    const Rigid3d truth = s.scene.query_views.images[view].cam_from_world;
    const Rigid3d prior = PerturbPose(truth, 0.05, 2.0, PerturbationFrame::kCameraCentre, 20 + view);
    const Image photo = Reexposed(Photo(s, truth), kGain, kOffset, 1.2);
    const LocalizeResult r = s.localizer->Refine(photo, s.camera, {prior}, options);
    ASSERT_NE(r.status, QueryStatus::kFailed) << r.reason;
    // Measured worst of the two views: 0.33 mm / 0.0052 deg.
    EXPECT_LT(CentreError(r.cam_from_world, truth), 0.0015) << "view " << view;
    EXPECT_LT(AngleDeg(r.cam_from_world, truth), 0.02) << "view " << view;
  }
}

}  // namespace
}  // namespace ugs
