// What a refinement does beyond its particles: the appearance row of a
// Scaffold-GS map with an embedding, the photometric fallback, and the
// verification of poses that lack `ok` evidence against their prior.
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <limits>
#include <sstream>

#include "localizer_impl.h"
#include "ugs/localize/appearance.h"
#include "ugs/localize/photometric_alignment.h"

namespace ugs {

using namespace localize_internal;

int Localizer::Impl::BestAppearanceRow(const QueryLevel& level, const Rigid3d& pose, const LocalizeOptions& options,
                                        tbb::task_arena& arena) const {
  const auto* scaffold = std::get_if<ScaffoldGsModel>(&map.model);
  if (scaffold == nullptr || scaffold->config.appearance_dim <= 0) return -1;
  const int rows = scaffold->num_appearance_embeddings;
  std::vector<double> difference(rows, std::numeric_limits<double>::infinity());
  arena.execute([&] {
    tbb::parallel_for(0, rows, [&](int row) {
      RenderOptions render_options = options.render;
      render_options.num_threads = 1;
      render_options.appearance_index = row;
      RenderResult render;
      renderers.Borrow()->Render(map.model, level.camera, pose, render_options, &render);
      difference[row] = MeanAbsoluteDifference(level.image, AdaptedRender(level.image, render, options.appearance),
                                               render.alpha, options.appearance.min_alpha);
    });
  });
  const int best = int(std::min_element(difference.begin(), difference.end()) - difference.begin());
  return std::isfinite(difference[best]) ? best : -1;
}

std::vector<int> Localizer::Impl::Support(const QueryLevel& level, const std::vector<Rigid3d>& poses,
                                         const LocalizeOptions& options, tbb::task_arena& arena) const {
  std::vector<int> support(poses.size(), 0);
  const bool adapt = options.appearance_use == AppearanceUse::kMatching || options.appearance_use == AppearanceUse::kBoth;
  arena.execute([&] {
    tbb::parallel_for(0, int(poses.size()), [&](int k) {
      RenderOptions render_options = options.render;
      render_options.num_threads = 1;
      RenderResult render;
      renderers.Borrow()->Render(map.model, level.camera, poses[k], render_options, &render);
      const Image image = adapt ? AdaptedRender(level.image, render, options.appearance) : ImageFromRender(render);
      for (const Match2D& m : MatchRender(*matcher, *level.matcher_query, image))
        support[k] += (m.query_pixel - m.render_pixel).norm() <= options.support_radius_px;
    });
  });
  return support;
}

int Localizer::Impl::KeepBestSupported(const QueryLevel& level, const Rigid3d& prior,
                                        const std::vector<std::pair<Rigid3d, const char*>>& candidates,
                                        const LocalizeOptions& options, tbb::task_arena& arena,
                                        LocalizeResult* result) const {
  const auto start = Clock::now();
  std::vector<Rigid3d> poses = {prior};
  for (const auto& [pose, what] : candidates) poses.push_back(pose);
  const std::vector<int> support = Support(level, poses, options, arena);
  int best = 0;
  for (std::size_t k = 1; k < support.size(); ++k)
    if (support[k] > support[best] && support[k] >= support[0] + options.min_support) best = int(k);
  std::ostringstream note;
  note << "support (matches within " << options.support_radius_px << " px at " << options.support_width
       << " px): prior " << support[0];
  for (std::size_t k = 0; k < candidates.size(); ++k) note << ", " << candidates[k].second << " " << support[k + 1];
  if (best == 0)
    note << ": no pose supported by " << options.min_support << " more than the prior, the prior is returned";
  result->reason += (result->reason.empty() ? "" : "; ") + note.str();
  result->stage_times.push_back({"verify", MsSince(start)});
  return best;
}

bool Localizer::Impl::PhotometricFallback(const Image& undistorted, const PinholeCamera& pinhole,
                                          const LocalizeOptions& options, tbb::task_arena& arena,
                                          LocalizeResult* result) const {
  const auto start = Clock::now();
  PhotometricAlignmentOptions o = options.photometric;
  o.render = options.render;  // LocalizeOptions::Validate keeps photometric.render at its default
  o.render.num_threads = options.num_threads;
  PhotometricAlignmentSummary summary;
  {
    RendererPool::Lease renderer = renderers.Borrow();
    arena.execute([&] {
      summary = AlignPhotometric(*renderer, map.model, pinhole, undistorted, result->cam_from_world, o);
    });
  }
  result->stage_times.push_back({"photometric", MsSince(start)});
  std::ostringstream note;
  note << std::setprecision(3);
  const bool adopted = summary.success;
  if (adopted) {
    result->cam_from_world = summary.cam_from_world;
    result->pose_source = PoseSource::kPhotometric;
    result->covariance_valid = false;  // the PnP's covariance was of another pose
    note << "pose from photometric alignment (ZNCC " << summary.initial_zncc << " -> " << summary.final_zncc << ", "
         << summary.num_renders << " renders of " << summary.num_gaussians << " Gaussians)";
  } else {
    note << "photometric alignment not kept (" << summary.failure_reason << ")";
  }
  result->reason += (result->reason.empty() ? "" : "; ") + note.str();
  return adopted;
}

}  // namespace ugs
