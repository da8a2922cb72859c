// The method's core claim, on a map whose geometry is wrong where it is
// poorly constrained: the uncertainty-guided PnP (beta > 0) is pulled less by
// that geometry than the same PnP with uniform weights (beta 0).
//
// The map: the built-in scene's clean cloud baked as in the uncertainty
// experiment (ugs/fixtures/uncertainty_evidence.h: every training view that
// sees a wall patch head-on is left out of the bake, so the patch is seen
// by one or two grazing views and its baked u is high), then the patch's
// Gaussians are shifted along the wall, as a training left to one grazing
// view would leave them. The shift reprojects under the PnP threshold at the
// working widths, so RANSAC keeps the patch's matches as inliers: only their
// weights can keep them from biasing the pose. The photos are renders of the
// clean cloud (the truth), not of the map localized against.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "small_scene.h"
#include "ugs/fixtures/uncertainty_evidence.h"
#include "ugs/localize/particles.h"
#include "ugs/localizer.h"

namespace ugs {
namespace {

using test::AngleDeg;
using test::CentreError;

struct ShiftedPatch {
  UncertaintyEvidence evidence;
  PinholeCamera camera;
  // The experiment's evaluation views: they see the patch and were not
  // baked (the dropped training views and the query views).
  std::vector<PosedImage> views;
  std::unique_ptr<Localizer> shifted;  // the map with the patch shifted, its baked u
  std::unique_ptr<Localizer> clean;    // the clean cloud, the same u
};

// The patch shifted by this much along the wall (x): at ~2.5 m and the
// default config's finest width (512 of 320 px: the query's own 320),
// 0.8 px of reprojection error, under the 1 px threshold.
constexpr double kShiftMetres = 0.008;

const ShiftedPatch& GetShiftedPatch() {
  static const ShiftedPatch* fixture = [] {
    auto* f = new ShiftedPatch;
    UncertaintyEvidenceOptions options = UncertaintyEvidenceOptions::Small();
    options.control = false;
    f->evidence = RunUncertaintyEvidence(options);
    f->camera = SynthCamera(options.scene);
    // Every third of them (the test's cost; the figures over all of them are
    // in the commit note): 8 views, 16 refinements per configuration.
    for (std::size_t k = 0; k < f->evidence.views.size(); k += 3) {
      const EvidenceView& v = f->evidence.views[k];
      f->views.push_back(v.set == "query" ? f->evidence.scene.query_views.images[v.index]
                                          : f->evidence.scene.training_views.images[v.index]);
    }
    GaussianCloud shifted = f->evidence.scene.clean;
    for (std::size_t i = 0; i < shifted.size(); ++i) {
      const EvidenceClass c = f->evidence.classes[i];
      if (c == EvidenceClass::kRegion || c == EvidenceClass::kRegionOther) shifted.means[3 * i] += float(kShiftMetres);
    }
    UncertaintyMap map;
    map.model = std::move(shifted);
    map.uncertainty = f->evidence.uncertainty;
    f->shifted = std::make_unique<Localizer>(map);
    map.model = f->evidence.scene.clean;
    f->clean = std::make_unique<Localizer>(std::move(map));
    return f;
  }();
  return *fixture;
}

Image Photo(const ShiftedPatch& f, const Rigid3d& cam_from_world) {
  const RenderResult r = Render(f.evidence.scene.clean, f.camera, cam_from_world);
  Image image(r.width, r.height, 3);
  image.data = r.rgb;
  return image;
}

struct Errors {
  double centre = 0, angle = 0;
  int ok = 0, runs = 0;
};

Errors MeanErrors(const ShiftedPatch& f, const Localizer& localizer, const LocalizeOptions& options) {
  Errors e;
  for (std::size_t view = 0; view < f.views.size(); ++view) {
    const Rigid3d truth = f.views[view].cam_from_world;
    const Image photo = Photo(f, truth);
    for (uint64_t draw = 0; draw < 2; ++draw) {
      const Rigid3d prior = PerturbPose(truth, 0.03, 1.0, PerturbationFrame::kCameraCentre, 100 * view + draw);
      const LocalizeResult r = localizer.Refine(photo, f.camera, {prior}, options);
      e.centre += CentreError(r.cam_from_world, truth);
      e.angle += AngleDeg(r.cam_from_world, truth);
      e.ok += r.status == QueryStatus::kOk;
      ++e.runs;
    }
  }
  e.centre /= e.runs;
  e.angle /= e.runs;
  return e;
}

TEST(UncertaintyPath, WeightsKeepAShiftedPoorlySeenPatchFromBiasingThePose) {
  const ShiftedPatch& f = GetShiftedPatch();
  ASSERT_GE(f.views.size(), 5u);
  LocalizeOptions uniform = NamedLocalizeConfig("default");
  uniform.num_particles = 4;  // the test's cost; the figures in docs/localization.md are at 8
  DisableUncertaintyWeights(&uniform);
  LocalizeOptions weighted = uniform;
  EnableUncertaintyWeights(&weighted);

  const Errors clean = MeanErrors(f, *f.clean, uniform);
  const Errors biased = MeanErrors(f, *f.shifted, uniform);
  const Errors guided = MeanErrors(f, *f.shifted, weighted);
  std::printf("mean centre error (mm) / angle (deg) over %d runs: clean map %.2f / %.3f, shifted patch %.2f / %.3f "
              "uniform, %.2f / %.3f weighted (beta %.1f); ok %d %d %d\n",
              clean.runs, 1e3 * clean.centre, clean.angle, 1e3 * biased.centre, biased.angle, 1e3 * guided.centre,
              guided.angle, kPaperBeta, clean.ok, biased.ok, guided.ok);
  // The shifted patch does bias the uniform PnP (the set-up works) ...
  EXPECT_GT(biased.centre, 1.3 * clean.centre);
  // ... and the weights take most of the bias away.
  EXPECT_LT(guided.centre - clean.centre, 0.5 * (biased.centre - clean.centre));
  EXPECT_EQ(guided.ok, guided.runs);
}

}  // namespace
}  // namespace ugs
