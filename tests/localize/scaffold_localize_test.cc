// The Localizer on a Scaffold-GS map: the small built-in scene's clean map
// distilled into Scaffold-GS (ugs-map distill's fitter) and baked with the
// Scaffold-GS Fisher; every particle's render decodes the anchors its own
// pose sees. The same queries reach the same statuses as on the explicit map,
// at centimetre accuracy, with the same result contract.
#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <random>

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

// The Scaffold-GS map given a per-photo appearance embedding: A = 4 more
// inputs to the colour MLP (random weights) and 5 random rows, so that each
// row colours the map differently, and not by a gain and offset alone.
UncertaintyMap WithAppearanceEmbedding(int rows) {
  UncertaintyMap map = ScaffoldMap();
  ScaffoldGsModel& model = std::get<ScaffoldGsModel>(map.model);
  constexpr int kA = 4;
  LinearLayer& hidden = model.color_mlp.hidden;
  std::mt19937 rng(17);
  std::normal_distribution<float> normal(0.f, 1.f);
  std::vector<float> weight;
  for (int o = 0; o < hidden.out; ++o) {
    weight.insert(weight.end(), hidden.weight.begin() + std::size_t(o) * hidden.in,
                  hidden.weight.begin() + std::size_t(o + 1) * hidden.in);
    for (int a = 0; a < kA; ++a) weight.push_back(0.6f * normal(rng));
  }
  hidden.weight = std::move(weight);
  hidden.in += kA;
  model.config.appearance_dim = kA;
  model.num_appearance_embeddings = rows;
  model.appearance_embedding.resize(std::size_t(rows) * kA);
  for (float& v : model.appearance_embedding) v = normal(rng);
  EXPECT_EQ(model.Validate(), "");
  return map;
}

// A photo taken in the appearance of training photo 3: best-at-prior finds
// that row from the prior, renders every particle with it, and localizes.
TEST(ScaffoldLocalizer, BestAtPriorFindsThePhotosAppearanceRow) {
  const SmallScene& f = GetSmallScene();
  const Localizer scaffold(WithAppearanceEmbedding(5));
  const Rigid3d truth = f.scene.query_views.images[1].cam_from_world;
  RenderOptions as_photo_3;
  as_photo_3.appearance_index = 3;
  MapRenderer renderer;
  RenderResult render;
  renderer.Render(scaffold.model(), f.camera, truth, as_photo_3, &render);
  Image photo(render.width, render.height, 3);
  photo.data = render.rgb;
  const Rigid3d prior = PerturbPose(truth, 0.02, 0.5, PerturbationFrame::kCameraCentre, 9);
  LocalizeOptions o = Quick("default");
  o.appearance_embedding = AppearanceEmbedding::kBestAtPrior;
  const LocalizeResult r = scaffold.Refine(photo, f.camera, {prior}, o);
  EXPECT_EQ(r.appearance_row, 3);
  EXPECT_EQ(r.status, QueryStatus::kOk) << r.reason;
  EXPECT_LT(CentreError(r.cam_from_world, truth), 0.01);
  // The mean row is the default, and what a map without an embedding reports.
  o.appearance_embedding = AppearanceEmbedding::kMean;
  EXPECT_EQ(scaffold.Refine(photo, f.camera, {prior}, o).appearance_row, -1);
  o.appearance_embedding = AppearanceEmbedding::kBestAtPrior;
  EXPECT_EQ(Localizer(ScaffoldMap()).Refine(photo, f.camera, {prior}, o).appearance_row, -1);
  // A row the map does not have is refused by the decoder.
  o.appearance_embedding = AppearanceEmbedding::kMean;
  o.render.appearance_index = 7;
  EXPECT_THROW(scaffold.Refine(photo, f.camera, {prior}, o), std::invalid_argument);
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
