// Localization from the map's retrieval index (docs/retrieval.md): queries
// without a prior, far-off priors rescued by the default config and not by
// GS-CPR, and a map without an index saying so. The small built-in scene's
// clean map, indexed from its renders at the 12 training poses.
#include <gtest/gtest.h>

#include "small_scene.h"
#include "ugs/mapper/retrieval_bake.h"

namespace ugs {
namespace {

using namespace test;

// The small scene's map with the index of its training views, and a
// Localizer over it.
const Localizer& IndexedLocalizer() {
  static const Localizer* localizer = [] {
    const SmallScene& s = GetSmallScene();
    UncertaintyMap map;
    map.model = s.scene.clean;
    RetrievalBakeOptions options;
    options.source = "renders";
    map.retrieval = BuildMapRetrievalIndex(map.model, s.scene.training_views.images, options);
    return new Localizer(std::move(map));
  }();
  return *localizer;
}

LocalizeOptions Quick(const std::string& config) {
  LocalizeOptions o = NamedLocalizeConfig(config);
  o.num_particles = 4;
  return o;
}

TEST(RetrievalLocalize, QueriesWithoutAPriorStartFromTheirNearestViews) {
  const SmallScene& s = GetSmallScene();
  int ok = 0;
  for (const PosedImage& query : s.scene.query_views.images) {
    const LocalizeResult r =
        IndexedLocalizer().Refine(Photo(s, query.cam_from_world), s.camera, {}, Quick("default"));
    std::printf("%s: %s, %.2f cm, %.3f deg, view %s (%s)\n", query.name.c_str(), QueryStatusName(r.status),
                100 * CentreError(r.cam_from_world, query.cam_from_world), AngleDeg(r.cam_from_world, query.cam_from_world),
                r.retrieved_view_name.c_str(), r.reason.c_str());
    EXPECT_EQ(r.prior_index, -1);
    ASSERT_GE(r.retrieved_view, 0);
    EXPECT_FALSE(r.retrieved_view_name.empty());
    if (r.status == QueryStatus::kOk) {
      ++ok;
      EXPECT_LT(CentreError(r.cam_from_world, query.cam_from_world), 0.05);
      EXPECT_LT(AngleDeg(r.cam_from_world, query.cam_from_world), 1.0);
    }
  }
  EXPECT_GE(ok, 4) << "of " << s.scene.query_views.images.size();
}

TEST(RetrievalLocalize, AFarPriorIsRescuedByTheDefaultConfigOnly) {
  const SmallScene& s = GetSmallScene();
  const PosedImage& query = s.scene.query_views.images[0];
  // Looking the other way, 50 cm aside: no particle's render shares a
  // feature with the photo. (60 cm and 25 deg the default config still
  // recovered from the prior itself.)
  const Eigen::Quaterniond turn(Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitY()));
  const Rigid3d far(turn * query.cam_from_world.rotation, query.cam_from_world.translation + Eigen::Vector3d(0.5, 0, 0));
  const Image photo = Photo(s, query.cam_from_world);
  const LocalizeResult rescued = IndexedLocalizer().Refine(photo, s.camera, {far}, Quick("default"));
  EXPECT_EQ(rescued.status, QueryStatus::kOk) << rescued.reason;
  EXPECT_GE(rescued.retrieved_view, 0);
  EXPECT_LT(CentreError(rescued.cam_from_world, query.cam_from_world), 0.05);
  const LocalizeResult gscpr = IndexedLocalizer().Refine(photo, s.camera, {far}, Quick("gscpr"));
  EXPECT_NE(gscpr.status, QueryStatus::kOk);
  EXPECT_EQ(gscpr.retrieved_view, -1);
}

TEST(RetrievalLocalize, WithoutAnIndexAQueryWithoutAPriorFailsSayingWhy) {
  const SmallScene& s = GetSmallScene();
  const LocalizeResult r = s.localizer->Refine(Photo(s, s.scene.query_views.images[0].cam_from_world), s.camera, {},
                                               Quick("default"));
  EXPECT_EQ(r.status, QueryStatus::kFailed);
  EXPECT_NE(r.reason.find("no pose prior given, and the map has no retrieval index"), std::string::npos) << r.reason;
  LocalizeOptions off = Quick("default");
  off.retrieve_without_prior = false;
  const LocalizeResult r2 =
      IndexedLocalizer().Refine(Photo(s, s.scene.query_views.images[0].cam_from_world), s.camera, {}, off);
  EXPECT_NE(r2.reason.find("retrieval without a prior is off"), std::string::npos) << r2.reason;
  LocalizeOptions bad = Quick("default");
  bad.retrieval_top_k = 0;
  EXPECT_NE(bad.Validate().find("retrieval_top_k must be in [1, 64], got 0"), std::string::npos);
}

}  // namespace
}  // namespace ugs
