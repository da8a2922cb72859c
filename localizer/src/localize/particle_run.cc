// One particle of one iteration (method-notes section 1): render at its
// pose, match the photo against the render, lift the matches with the
// render's depth, solve the absolute pose, score the result.
#include <algorithm>

#include "localizer_impl.h"
#include "ugs/localize/appearance.h"
#include "ugs/localize/correspondences.h"
#include "ugs/localize/ssim.h"
#include "ugs/render/uncertainty_render.h"

namespace ugs {
namespace localize_internal {
namespace {

// The lifted correspondences with the PnP's inlier flags, their 2D points
// moved from the level camera to the query-size undistorted camera.
std::vector<ResultCorrespondence> KeptCorrespondences(const LiftedCorrespondences& lifted,
                                                      const std::vector<char>& inlier_mask,
                                                      const PinholeCamera& level, const PinholeCamera& query) {
  std::vector<ResultCorrespondence> out(lifted.size());
  for (std::size_t i = 0; i < out.size(); ++i) {
    const Eigen::Vector2d& p = lifted.pnp.points2D[i];
    out[i].point2D = {(p.x() - level.cx) / level.fx * query.fx + query.cx,
                      (p.y() - level.cy) / level.fy * query.fy + query.cy};
    out[i].point3D_in_world = lifted.pnp.points3D_in_world[i];
    out[i].uncertainty = i < lifted.pnp.uncertainty.size() ? lifted.pnp.uncertainty[i] : 0.0;
    out[i].inlier = i < inlier_mask.size() && inlier_mask[i];
  }
  return out;
}

AbsolutePoseResult SolvePose(const PinholeCamera& camera, const LiftedCorrespondences& lifted,
                             const IterationOptions& it, const LocalizeOptions& options, uint64_t stream_seed) {
  if (it.estimator == PnpEstimator::kUpnp) {
    UpnpRansacOptions o = options.upnp;
    o.max_reprojection_error = options.max_reprojection_error;
    o.seed = stream_seed;
    return EstimateAbsolutePoseUpnp(camera, lifted.pnp, o);
  }
  OpenCvRansacOptions o = options.opencv;
  o.max_reprojection_error = options.max_reprojection_error;
  AbsolutePoseResult pnp = EstimateAbsolutePoseOpenCv(camera, lifted.pnp, o);
  if (pnp.success && !pnp.covariance_valid) {
    // OpenCV gives no covariance; the status needs one: the same estimate
    // as the UPnP's, over the inliers with unit weights.
    std::vector<double> weights(pnp.inlier_mask.begin(), pnp.inlier_mask.end());
    const PoseCovariance c =
        EstimatePoseCovariance(camera, lifted.pnp.points2D, lifted.pnp.points3D_in_world, weights,
                               RobustLoss::kTrivial, 1.0, pnp.cam_from_world, 0, o.max_reprojection_error);
    pnp.covariance = c.covariance;
    pnp.covariance_valid = c.valid;
  }
  return pnp;
}

bool AdaptsMatching(AppearanceUse use) { return use == AppearanceUse::kMatching || use == AppearanceUse::kBoth; }
bool AdaptsScoring(AppearanceUse use) { return use == AppearanceUse::kScoring || use == AppearanceUse::kBoth; }

}  // namespace

Image ImageFromRender(const RenderResult& render) {
  Image image;
  image.width = render.width;
  image.height = render.height;
  image.channels = 3;
  image.data = render.rgb;
  return image;
}

Image AdaptedRender(const Image& photo, const RenderResult& render, const AppearanceOptions& options) {
  const Image image = ImageFromRender(render);
  return ApplyAppearance(FitAppearance(photo, image, render.alpha, options), image);
}

}  // namespace localize_internal

using namespace localize_internal;

ParticleOutcome Localizer::Impl::RunParticle(const QueryLevel& level, const Rigid3d& start,
                                             const IterationOptions& it, const LocalizeOptions& options,
                                             int render_threads, uint64_t stream_seed) const {
  ParticleOutcome out;
  out.trace.start_cam_from_world = start;
  out.trace.refined_cam_from_world = start;

  RenderOptions render_options = options.render;
  render_options.num_threads = render_threads;
  RendererPool::Lease renderer = renderers.Borrow();
  RenderResult render;
  std::vector<float> uncertainty;
  auto t0 = Clock::now();
  // A Scaffold-GS map decodes the anchors this particle's pose sees.
  if (has_uncertainty()) {
    renderer->RenderWithUncertainty(map.model, map.uncertainty, level.camera, start, render_options,
                                    options.uncertainty_composite, &render, &uncertainty);
  } else {
    renderer->Render(map.model, level.camera, start, render_options, &render);
  }
  out.ms.render = MsSince(t0);

  t0 = Clock::now();
  const Image render_image = AdaptsMatching(options.appearance_use)
                                 ? AdaptedRender(level.image, render, options.appearance)
                                 : ImageFromRender(render);
  const std::vector<Match2D> matches = MatchRender(*matcher, *level.matcher_query, render_image);
  out.ms.match = MsSince(t0);
  out.trace.num_matches = int(matches.size());

  t0 = Clock::now();
  const RenderedGeometry geometry =
      RenderedGeometry::FromRender(render, options.lifting.depth, has_uncertainty() ? &uncertainty : nullptr);
  const LiftedCorrespondences lifted =
      LiftMatches(matches, geometry, level.camera, start, options.lifting, options.max_correspondences);
  out.ms.lift = MsSince(t0);
  out.trace.num_lifted = int(lifted.size());

  t0 = Clock::now();
  out.pnp = SolvePose(level.camera, lifted, it, options, stream_seed);
  out.ms.pnp = MsSince(t0);
  out.trace.solved = out.pnp.success;
  if (!out.pnp.success) {
    out.trace.failure = out.pnp.failure_reason;
    if (RenderCoverage(render, options.lifting.min_alpha > 0 ? options.lifting.min_alpha : 0.5) < 0.01)
      out.trace.failure = "the map renders almost nothing at this pose (prior outside the map or facing away); " +
                          out.trace.failure;
    return out;
  }
  out.trace.refined_cam_from_world = out.pnp.cam_from_world;
  out.trace.num_inliers = out.pnp.num_inliers;
  if (options.keep_correspondences)
    out.correspondences = KeptCorrespondences(lifted, out.pnp.inlier_mask, level.camera, level.query_camera);

  t0 = Clock::now();
  if (it.score == ParticleScore::kSsim4) {
    RenderResult rerender;
    renderer->Render(map.model, level.camera, out.pnp.cam_from_world, render_options, &rerender);
    const Image compared = AdaptsScoring(options.appearance_use)
                               ? AdaptedRender(level.image, rerender, options.appearance)
                               : ImageFromRender(rerender);
    const double ssim = std::max(0.0, MeanSsim(level.image, compared));
    out.trace.score = ssim * ssim * ssim * ssim;
  } else {
    out.trace.score = ScoreCorrespondences(lifted, out.pnp.inlier_mask, it.score, options.upnp);
  }
  out.ms.score = MsSince(t0);
  return out;
}

}  // namespace ugs
