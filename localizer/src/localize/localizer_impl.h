// The Localizer's state and the steps of a refinement that touch the map:
// one particle's render-match-lift-solve-score, the verification of poses
// without `ok` evidence, the photometric fallback and the appearance row.
// Every method is const: the map and the matcher never change after
// construction; the renderer pool is internally synchronised.
#pragma once

#include <tbb/task_arena.h>

#include <chrono>
#include <memory>
#include <utility>
#include <vector>

#include "query_level.h"
#include "renderer_pool.h"
#include "ugs/localizer.h"

namespace ugs {
namespace localize_internal {

using Clock = std::chrono::steady_clock;
inline double MsSince(Clock::time_point start) {
  return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

// A render's colour as an image, as matchers and scores read it.
Image ImageFromRender(const RenderResult& render);

// The render mapped to the photo's exposure and white balance, fitted over
// the pixels the map covers in this render.
Image AdaptedRender(const Image& photo, const RenderResult& render, const AppearanceOptions& options);

// Per-stage CPU milliseconds of one particle.
struct StageMs {
  double render = 0, match = 0, lift = 0, pnp = 0, score = 0;
};

struct ParticleOutcome {
  ParticleTrace trace;
  AbsolutePoseResult pnp;
  StageMs ms;
  // LocalizeOptions::keep_correspondences only, at the level's width.
  std::vector<ResultCorrespondence> correspondences;
};

}  // namespace localize_internal

struct Localizer::Impl {
  using QueryLevel = localize_internal::QueryLevel;
  using ParticleOutcome = localize_internal::ParticleOutcome;

  UncertaintyMap map;
  std::shared_ptr<const Matcher> matcher;
  localize_internal::RendererPool renderers{localize_internal::DefaultMaxIdleRenderers()};

  bool has_uncertainty() const { return !map.uncertainty.empty(); }

  // One particle of one iteration: render at start, match, lift, solve, score.
  ParticleOutcome RunParticle(const QueryLevel& level, const Rigid3d& start, const IterationOptions& it,
                              const LocalizeOptions& options, int render_threads, uint64_t stream_seed) const;

  // The photometric fallback from result->cam_from_world: adopts the aligned
  // pose when the alignment trusts it (true); says which in result->reason.
  bool PhotometricFallback(const Image& undistorted, const PinholeCamera& pinhole, const LocalizeOptions& options,
                           tbb::task_arena& arena, LocalizeResult* result) const;

  // The appearance row whose render at pose, adapted to the photo, differs
  // from it least (AppearanceEmbedding::kBestAtPrior); -1 for a map without
  // an embedding.
  int BestAppearanceRow(const QueryLevel& level, const Rigid3d& pose, const LocalizeOptions& options,
                        tbb::task_arena& arena) const;

  // Matches of the photo against the render at pose whose two pixels lie
  // within support_radius_px (LocalizeOptions::verify_low_confidence), per
  // pose, in parallel.
  std::vector<int> Support(const QueryLevel& level, const std::vector<Rigid3d>& poses, const LocalizeOptions& options,
                           tbb::task_arena& arena) const;

  // A pose without `ok` evidence against the prior it came from
  // (verify_low_confidence): the candidates after the prior, in order, each
  // named; the best supported one with min_support more than the prior is
  // kept (the earliest on ties). Notes the counts in result->reason and the
  // time in its stages. Returns the index kept, 0 for the prior.
  int KeepBestSupported(const QueryLevel& level, const Rigid3d& prior,
                        const std::vector<std::pair<Rigid3d, const char*>>& candidates, const LocalizeOptions& options,
                        tbb::task_arena& arena, LocalizeResult* result) const;
};

}  // namespace ugs
