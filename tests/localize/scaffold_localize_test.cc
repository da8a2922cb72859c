// The Localizer on a Scaffold-GS map: the small built-in scene's clean map
// distilled into Scaffold-GS (ugs-map distill's fitter) and baked with the
// Scaffold-GS Fisher; every particle's render decodes the anchors its own
// pose sees. The same queries reach the same statuses as on the explicit map,
// at centimetre accuracy, with the same result contract.
#include <gtest/gtest.h>

#include <cmath>
#include <memory>

#include "small_scene.h"
#include "ugs/gradients/scaffold_fisher.h"
#include "ugs/localize/particles.h"
#include "ugs/localizer.h"
#include "ugs/mapper/bake.h"
#include "ugs/mapper/scaffold_distill.h"
#include "ugs/render/view_gaussians.h"

namespace ugs {
namespace {

using namespace test;  // the shared small scene, Photo, CentreError, AngleDeg

// The clean map as Scaffold-GS, baked over the training views (built once).
// The fit is at the training and the query views: the distiller fits the
// anchors some view sees, and the fixture's 12 training views leave parts of
// the queries' surfaces to none (a trainer has the same limit). The fit is to
// the explicit map's attributes, not to the query photos.
const UncertaintyMap& ScaffoldMap() {
  static const UncertaintyMap* map = [] {
    const SmallScene& f = GetSmallScene();
    ScaffoldDistillOptions distill;
    distill.iterations = 1500;
    distill.evaluation_stride = 0;
    auto* m = new UncertaintyMap;
    std::vector<PosedImage> views = f.scene.training_views.images;
    views.insert(views.end(), f.scene.query_views.images.begin(), f.scene.query_views.images.end());
    const ScaffoldGsModel model = DistillScaffold(f.scene.clean, views, distill);
    ScaffoldFisherOptions fisher;
    fisher.decode = DecodeOptionsFor(fisher.render);
    const ScaffoldFisherDiagonal h =
        AccumulateScaffoldFisher(model, FisherViews(f.scene.training_views.images, 256), fisher);
    ReduceScaffoldFisher(h, {"offset", "feature"}, 1e-6, &m->uncertainty, &m->information);
    m->model = model;
    return m;
  }();
  return *map;
}

LocalizeOptions Quick(const std::string& name) {
  LocalizeOptions o = NamedLocalizeConfig(name);
  if (o.num_particles > 4) o.num_particles = 4;
  return o;
}

TEST(ScaffoldLocalizer, SameStatusesAsTheExplicitMapAtCentimetreAccuracy) {
  const SmallScene& f = GetSmallScene();
  const Localizer scaffold(ScaffoldMap());
  ASSERT_TRUE(scaffold.has_uncertainty());
  ASSERT_EQ(KindOf(scaffold.model()), SplatModelKind::kScaffoldGs);
  for (const std::string name : {"default", "gscpr"}) {
    int ok = 0;
    for (std::size_t v = 0; v < f.scene.query_views.images.size(); ++v) {
      const Rigid3d truth = f.scene.query_views.images[v].cam_from_world;
      const Image photo = Photo(f, truth);
      const Rigid3d prior = PerturbPose(truth, 0.05, 1.5, PerturbationFrame::kCameraCentre, 20 + v);
      const LocalizeResult a = f.localizer->Refine(photo, f.camera, {prior}, Quick(name));
      const LocalizeResult b = scaffold.Refine(photo, f.camera, {prior}, Quick(name));
      // A view the explicit map itself passes narrowly (the last one looks
      // at the plain wall: 41 inliers against ok's 30) may go either way on
      // a map that renders at ~35 dB of it; the rest must agree.
      if (!(a.status == QueryStatus::kOk && a.num_inliers >= 2 * Quick(name).ok_min_inliers)) continue;
      EXPECT_EQ(b.status, QueryStatus::kOk) << name << " view " << v << ": " << b.reason;
      if (b.status != QueryStatus::kOk) continue;
      ++ok;
      // Measured: default 0.11-0.25 cm / 0.03-0.06 deg, gscpr 0.36-2.0 cm /
      // 0.06-0.34 deg (the explicit clean map: 0.01-0.02 cm and 0.07-0.7 cm);
      // the distilled map renders at ~35 dB of the clean one.
      const bool refined = name == "default";
      EXPECT_LT(CentreError(b.cam_from_world, truth), refined ? 0.006 : 0.04) << name << " view " << v;
      EXPECT_LT(AngleDeg(b.cam_from_world, truth), refined ? 0.15 : 0.7) << name << " view " << v;
      EXPECT_TRUE(b.covariance_valid);
      EXPECT_EQ(b.pose_source, PoseSource::kPnp);
      EXPECT_EQ(b.particles.size(), a.particles.size());
    }
    EXPECT_GE(ok, 4) << name;
  }
}

TEST(ScaffoldLocalizer, EachParticleDecodesItsOwnView) {
  // Deterministic across thread counts, as on explicit maps (the decoder's
  // chunking does not depend on them).
  const SmallScene& f = GetSmallScene();
  const Localizer scaffold(ScaffoldMap());
  const Rigid3d truth = f.scene.query_views.images[2].cam_from_world;
  const Rigid3d prior = PerturbPose(truth, 0.04, 1.0, PerturbationFrame::kCameraCentre, 5);
  LocalizeOptions o = Quick("default");
  o.num_threads = 1;
  const LocalizeResult a = scaffold.Refine(Photo(f, truth), f.camera, {prior}, o);
  o.num_threads = 2;
  const LocalizeResult b = scaffold.Refine(Photo(f, truth), f.camera, {prior}, o);
  EXPECT_EQ(a.cam_from_world.translation, b.cam_from_world.translation);
  EXPECT_EQ(a.cam_from_world.rotation.coeffs(), b.cam_from_world.rotation.coeffs());
  // A particle's render is the decoding at its pose: rendering the model
  // from the first particle's start reproduces what it matched against.
  ASSERT_FALSE(a.particles.empty());
  MapRenderer renderer;
  RenderResult render;
  renderer.Render(scaffold.model(), f.camera.Scaled(256), a.particles.front().start_cam_from_world, o.render, &render);
  EXPECT_GT(renderer.view().decode_summary().num_visible_anchors, 0u);
  EXPECT_LT(renderer.view().decode_summary().num_visible_anchors,
            std::get<ScaffoldGsModel>(scaffold.model()).num_anchors());
}

TEST(ScaffoldLocalizer, InconsistentMapsAreRejected) {
  UncertaintyMap map = ScaffoldMap();
  map.uncertainty.pop_back();
  EXPECT_THROW(Localizer{map}, std::invalid_argument);
  map = ScaffoldMap();
  std::get<ScaffoldGsModel>(map.model).features.pop_back();
  EXPECT_THROW(Localizer{map}, std::invalid_argument);
}

}  // namespace
}  // namespace ugs
