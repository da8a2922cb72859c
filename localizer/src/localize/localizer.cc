#include "ugs/localizer.h"

#include <tbb/parallel_for.h>
#include <Eigen/Eigenvalues>
#include <tbb/task_arena.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <iomanip>
#include <limits>
#include <map>
#include <mutex>
#include <numeric>
#include <sstream>
#include <stdexcept>

#include "ugs/formats/map_source.h"
#include "ugs/localize/appearance.h"
#include "ugs/localize/correspondences.h"
#include "ugs/localize/particles.h"
#include "ugs/localize/photometric_alignment.h"
#include "ugs/localize/ssim.h"
#include "ugs/render/uncertainty_render.h"
#include "ugs/render/view_gaussians.h"

namespace ugs {
namespace {

using Clock = std::chrono::steady_clock;
double MsSince(Clock::time_point start) {
  return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

// The query photo at one working width, with its matcher state: features are
// computed once per width, not once per particle.
struct QueryLevel {
  int width = 0;
  PinholeCamera camera;  // undistorted, scaled
  PinholeCamera query_camera;  // undistorted, at the query's size
  Image image;
  std::unique_ptr<MatcherQuery> matcher_query;
};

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

Image ImageFromRender(const RenderResult& render) {
  Image image;
  image.width = render.width;
  image.height = render.height;
  image.channels = 3;
  image.data = render.rgb;
  return image;
}

// The render mapped to the photo's exposure and white balance, fitted over
// the pixels the map covers in this render.
Image AdaptedRender(const Image& photo, const RenderResult& render, const AppearanceOptions& options) {
  const Image image = ImageFromRender(render);
  return ApplyAppearance(FitAppearance(photo, image, render.alpha, options), image);
}

// Checks what Refine is given; empty when usable, else the failure reason.
std::string CheckQuery(const Image& image, const PinholeCamera& camera) {
  if (std::string e = camera.Validate(); !e.empty()) return "camera: " + e;
  if (image.width <= 0 || image.height <= 0 || image.data.empty()) return "the query image is empty";
  if (image.channels != 1 && image.channels != 3)
    return "the query image has " + std::to_string(image.channels) + " channels (1 or 3 expected)";
  if (image.data.size() != std::size_t(image.width) * image.height * image.channels)
    return "the query image's pixel buffer does not match its size";
  if (image.width != camera.width || image.height != camera.height) {
    std::ostringstream s;
    s << "the query image is " << image.width << "x" << image.height << " but its camera is " << camera.width << "x"
      << camera.height << " (intrinsics do not match the image)";
    return s.str();
  }
  return {};
}

// Normalises and validates priors: finite, non-zero quaternions are
// normalised; the rest are dropped (their indices are kept for the result).
std::vector<std::pair<int, Rigid3d>> UsablePriors(const std::vector<Rigid3d>& priors, std::string* dropped) {
  std::vector<std::pair<int, Rigid3d>> usable;
  for (std::size_t i = 0; i < priors.size(); ++i) {
    const Eigen::Vector4d q = priors[i].rotation.coeffs();
    const double norm = q.norm();
    if (!q.allFinite() || !priors[i].translation.allFinite() || !(norm > 1e-6)) {
      *dropped += (dropped->empty() ? "" : "; ") + std::string("prior ") + std::to_string(i) +
                  " has a non-finite or zero quaternion or translation";
      continue;
    }
    usable.emplace_back(int(i), Rigid3d(priors[i].rotation.normalized(), priors[i].translation));
  }
  return usable;
}

// 1-sigma of the camera centre along its worst direction, and of the rotation.
void CovarianceSigmas(const Eigen::Matrix<double, 6, 6>& covariance, double* centre, double* rotation_deg) {
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> c(covariance.bottomRightCorner<3, 3>());
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> r(covariance.topLeftCorner<3, 3>());
  *centre = std::sqrt(std::max(c.eigenvalues().maxCoeff(), 0.0));
  *rotation_deg = std::sqrt(std::max(r.eigenvalues().maxCoeff(), 0.0)) * 180.0 / M_PI;
}

}  // namespace

struct Localizer::Impl {
  UncertaintyMap map;
  std::shared_ptr<const Matcher> matcher;

  // Renderers keep their working memory (the rasterizer's and, for
  // Scaffold-GS maps, the decoder's) between frames; Refine borrows one per
  // running particle.
  std::mutex pool_mutex;
  std::vector<std::unique_ptr<MapRenderer>> pool;

  std::unique_ptr<MapRenderer> Borrow() {
    std::lock_guard<std::mutex> lock(pool_mutex);
    if (pool.empty()) return std::make_unique<MapRenderer>();
    std::unique_ptr<MapRenderer> r = std::move(pool.back());
    pool.pop_back();
    return r;
  }
  void Return(std::unique_ptr<MapRenderer> r) {
    std::lock_guard<std::mutex> lock(pool_mutex);
    pool.push_back(std::move(r));
  }

  bool has_uncertainty() const { return !map.uncertainty.empty(); }

  // The photometric fallback from result->cam_from_world: adopts the aligned
  // pose when the alignment trusts it (true); says which in result->reason.
  bool PhotometricFallback(const Image& undistorted, const PinholeCamera& pinhole, const LocalizeOptions& options,
                           tbb::task_arena& arena, LocalizeResult* result);

  // The appearance row whose render at pose, adapted to the photo, differs
  // from it least (AppearanceEmbedding::kBestAtPrior); -1 for a map without
  // an embedding.
  int BestAppearanceRow(const QueryLevel& level, const Rigid3d& pose, const LocalizeOptions& options,
                        tbb::task_arena& arena);

  // Matches of the photo against the render at pose whose two pixels lie
  // within support_radius_px (LocalizeOptions::verify_low_confidence), per
  // pose, in parallel.
  std::vector<int> Support(const QueryLevel& level, const std::vector<Rigid3d>& poses, const LocalizeOptions& options,
                           tbb::task_arena& arena);

  // A pose without `ok` evidence against the prior it came from
  // (verify_low_confidence): the candidates after the prior, in order, each
  // named; the best supported one with min_support more than the prior is
  // kept (the earliest on ties). Notes the counts in result->reason and the
  // time in its stages. Returns the index kept, 0 for the prior.
  int KeepBestSupported(const QueryLevel& level, const Rigid3d& prior,
                        const std::vector<std::pair<Rigid3d, const char*>>& candidates, const LocalizeOptions& options,
                        tbb::task_arena& arena, LocalizeResult* result);

  ParticleOutcome RunParticle(const QueryLevel& level, const Rigid3d& start, const IterationOptions& it,
                              const LocalizeOptions& options, int render_threads, uint64_t stream_seed);
};

ParticleOutcome Localizer::Impl::RunParticle(const QueryLevel& level, const Rigid3d& start,
                                             const IterationOptions& it, const LocalizeOptions& options,
                                             int render_threads, uint64_t stream_seed) {
  ParticleOutcome out;
  out.trace.start_cam_from_world = start;
  out.trace.refined_cam_from_world = start;

  RenderOptions render_options = options.render;
  render_options.num_threads = render_threads;
  std::unique_ptr<MapRenderer> renderer = Borrow();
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
  const bool adapt_matching =
      options.appearance_use == AppearanceUse::kMatching || options.appearance_use == AppearanceUse::kBoth;
  const bool adapt_scoring =
      options.appearance_use == AppearanceUse::kScoring || options.appearance_use == AppearanceUse::kBoth;
  const Image render_image =
      adapt_matching ? AdaptedRender(level.image, render, options.appearance) : ImageFromRender(render);
  std::vector<Match2D> matches = matcher->Match(*level.matcher_query, render_image);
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
  if (it.estimator == PnpEstimator::kOpenCvEpnp) {
    OpenCvRansacOptions o = options.opencv;
    o.max_reprojection_error = options.max_reprojection_error;
    out.pnp = EstimateAbsolutePoseOpenCv(level.camera, lifted.pnp, o);
    if (out.pnp.success && !out.pnp.covariance_valid) {
      // OpenCV gives no covariance; the status needs one: the same estimate
      // as the UPnP's, over the inliers with unit weights.
      std::vector<double> weights(out.pnp.inlier_mask.begin(), out.pnp.inlier_mask.end());
      const PoseCovariance c =
          EstimatePoseCovariance(level.camera, lifted.pnp.points2D, lifted.pnp.points3D_in_world, weights,
                                 RobustLoss::kTrivial, 1.0, out.pnp.cam_from_world, 0, o.max_reprojection_error);
      out.pnp.covariance = c.covariance;
      out.pnp.covariance_valid = c.valid;
    }
  } else {
    UpnpRansacOptions o = options.upnp;
    o.max_reprojection_error = options.max_reprojection_error;
    o.seed = stream_seed;
    out.pnp = EstimateAbsolutePoseUpnp(level.camera, lifted.pnp, o);
  }
  out.ms.pnp = MsSince(t0);
  out.trace.solved = out.pnp.success;
  if (!out.pnp.success) {
    out.trace.failure = out.pnp.failure_reason;
    if (RenderCoverage(render, options.lifting.min_alpha > 0 ? options.lifting.min_alpha : 0.5) < 0.01)
      out.trace.failure = "the map renders almost nothing at this pose (prior outside the map or facing away); " +
                          out.trace.failure;
  }
  if (out.pnp.success) {
    out.trace.refined_cam_from_world = out.pnp.cam_from_world;
    out.trace.num_inliers = out.pnp.num_inliers;
    if (options.keep_correspondences)
      out.correspondences = KeptCorrespondences(lifted, out.pnp.inlier_mask, level.camera, level.query_camera);
  }

  t0 = Clock::now();
  if (out.pnp.success) {
    if (it.score == ParticleScore::kSsim4) {
      RenderResult rerender;
      renderer->Render(map.model, level.camera, out.pnp.cam_from_world, render_options, &rerender);
      const Image compared =
          adapt_scoring ? AdaptedRender(level.image, rerender, options.appearance) : ImageFromRender(rerender);
      const double ssim = std::max(0.0, MeanSsim(level.image, compared));
      out.trace.score = ssim * ssim * ssim * ssim;
    } else {
      out.trace.score = ScoreCorrespondences(lifted, out.pnp.inlier_mask, it.score, options.upnp);
    }
  }
  out.ms.score = MsSince(t0);
  Return(std::move(renderer));
  return out;
}

int Localizer::Impl::BestAppearanceRow(const QueryLevel& level, const Rigid3d& pose, const LocalizeOptions& options,
                                        tbb::task_arena& arena) {
  const auto* scaffold = std::get_if<ScaffoldGsModel>(&map.model);
  if (scaffold == nullptr || scaffold->config.appearance_dim <= 0) return -1;
  const int rows = scaffold->num_appearance_embeddings;
  std::vector<double> difference(rows, std::numeric_limits<double>::infinity());
  arena.execute([&] {
    tbb::parallel_for(0, rows, [&](int row) {
      RenderOptions render_options = options.render;
      render_options.num_threads = 1;
      render_options.appearance_index = row;
      std::unique_ptr<MapRenderer> renderer = Borrow();
      RenderResult render;
      renderer->Render(map.model, level.camera, pose, render_options, &render);
      Return(std::move(renderer));
      difference[row] = MeanAbsoluteDifference(level.image, AdaptedRender(level.image, render, options.appearance),
                                               render.alpha, options.appearance.min_alpha);
    });
  });
  const int best = int(std::min_element(difference.begin(), difference.end()) - difference.begin());
  return std::isfinite(difference[best]) ? best : -1;
}

std::vector<int> Localizer::Impl::Support(const QueryLevel& level, const std::vector<Rigid3d>& poses,
                                         const LocalizeOptions& options, tbb::task_arena& arena) {
  std::vector<int> support(poses.size(), 0);
  const bool adapt = options.appearance_use == AppearanceUse::kMatching || options.appearance_use == AppearanceUse::kBoth;
  arena.execute([&] {
    tbb::parallel_for(0, int(poses.size()), [&](int k) {
      RenderOptions render_options = options.render;
      render_options.num_threads = 1;
      std::unique_ptr<MapRenderer> renderer = Borrow();
      RenderResult render;
      renderer->Render(map.model, level.camera, poses[k], render_options, &render);
      Return(std::move(renderer));
      const Image image = adapt ? AdaptedRender(level.image, render, options.appearance) : ImageFromRender(render);
      for (const Match2D& m : matcher->Match(*level.matcher_query, image))
        support[k] += (m.query_pixel - m.render_pixel).norm() <= options.support_radius_px;
    });
  });
  return support;
}

int Localizer::Impl::KeepBestSupported(const QueryLevel& level, const Rigid3d& prior,
                                        const std::vector<std::pair<Rigid3d, const char*>>& candidates,
                                        const LocalizeOptions& options, tbb::task_arena& arena,
                                        LocalizeResult* result) {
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
                                          LocalizeResult* result) {
  const auto start = Clock::now();
  PhotometricAlignmentOptions o = options.photometric;
  o.render = options.render;
  o.render.num_threads = options.num_threads;
  std::unique_ptr<MapRenderer> renderer = Borrow();
  PhotometricAlignmentSummary summary;
  arena.execute([&] {
    summary = AlignPhotometric(*renderer, map.model, pinhole, undistorted, result->cam_from_world, o);
  });
  Return(std::move(renderer));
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

QueryResult ToQueryResult(const std::string& name, const LocalizeResult& result) {
  QueryResult out;
  out.name = name;
  out.status = result.status;
  out.reason = result.reason;
  out.cam_from_world = result.cam_from_world;
  out.pose_source = result.pose_source;
  out.num_inliers = result.num_inliers;
  if (result.covariance_valid) out.covariance = result.covariance;
  out.stage_times = result.stage_times;
  out.prior_index = result.prior_index;
  out.score = result.score;
  return out;
}

Localizer::Localizer(UncertaintyMap map, std::shared_ptr<const Matcher> matcher) : impl_(std::make_unique<Impl>()) {
  if (std::string e = ValidateSplatModel(map.model); !e.empty()) throw std::invalid_argument("Localizer: " + e);
  if (!map.uncertainty.empty() && map.uncertainty.size() != NumElements(map.model))
    throw std::invalid_argument("Localizer: " + std::to_string(map.uncertainty.size()) + " uncertainty values for " +
                                std::to_string(NumElements(map.model)) + " map elements");
  for (std::size_t i = 0; i < map.uncertainty.size(); ++i)
    if (!std::isfinite(map.uncertainty[i]))
      throw std::invalid_argument("Localizer: uncertainty[" + std::to_string(i) + "] is not finite");
  impl_->map = std::move(map);
  impl_->matcher = matcher ? std::move(matcher) : std::shared_ptr<const Matcher>(MakeFeatureMatcher({}, {}));
}

Localizer::~Localizer() = default;
Localizer::Localizer(Localizer&&) noexcept = default;
Localizer& Localizer::operator=(Localizer&&) noexcept = default;

Localizer Localizer::FromFile(const std::string& path, std::shared_ptr<const Matcher> matcher) {
  return Localizer(ReadMapSource(path), std::move(matcher));
}

const SplatModel& Localizer::model() const { return impl_->map.model; }
bool Localizer::has_uncertainty() const { return impl_->has_uncertainty(); }
const Matcher& Localizer::matcher() const { return *impl_->matcher; }

LocalizeResult Localizer::Refine(const Image& image, const PinholeCamera& camera, const std::vector<Rigid3d>& priors,
                                 const LocalizeOptions& requested) const {
  if (std::string e = requested.Validate(); !e.empty()) throw std::invalid_argument("LocalizeOptions: " + e);
  if (const auto* scaffold = std::get_if<ScaffoldGsModel>(&impl_->map.model);
      scaffold && scaffold->config.appearance_dim > 0 &&
      requested.render.appearance_index >= scaffold->num_appearance_embeddings)
    throw std::invalid_argument("LocalizeOptions: render.appearance_index " +
                                std::to_string(requested.render.appearance_index) + " is not a row of the map's " +
                                std::to_string(scaffold->num_appearance_embeddings) + " appearance embeddings");
  // Copied: the appearance row chosen for this query goes into its renders.
  LocalizeOptions options = requested;
  const auto total_start = Clock::now();
  LocalizeResult result;
  std::string dropped;
  const std::vector<std::pair<int, Rigid3d>> usable = UsablePriors(priors, &dropped);
  if (!usable.empty()) {
    result.cam_from_world = usable.front().second;
    result.prior_index = usable.front().first;
  }
  const auto fail = [&](std::string reason) {
    result.status = QueryStatus::kFailed;
    result.reason = std::move(reason);
    result.stage_times.push_back({"total", MsSince(total_start)});
    return result;
  };
  if (priors.empty()) return fail("no pose prior given");
  if (usable.empty()) return fail("no usable pose prior: " + dropped);
  if (std::string e = CheckQuery(image, camera); !e.empty()) return fail(e);
  if (NumElements(impl_->map.model) == 0) return fail("the map holds no Gaussians");

  tbb::task_arena arena(options.num_threads > 0 ? options.num_threads : tbb::task_arena::automatic);
  // Undistort once, then one level per distinct working width.
  auto t0 = Clock::now();
  const PinholeCamera pinhole = camera.WithoutDistortion();
  const Image undistorted = camera.distortion.IsZero() ? image : UndistortImage(image, camera);
  std::map<int, QueryLevel> levels;
  const auto level_at = [&](int width) -> const QueryLevel& {
    auto it = levels.find(width);
    if (it != levels.end()) return it->second;
    QueryLevel level;
    level.width = width;
    level.camera = width == camera.width ? pinhole : pinhole.Scaled(width);
    level.query_camera = pinhole;
    level.image = width == camera.width ? undistorted : ResizeImage(undistorted, width, level.camera.height);
    level.matcher_query = impl_->matcher->Prepare(level.image);
    return levels.emplace(width, std::move(level)).first->second;
  };
  for (const IterationOptions& it : options.iterations) level_at(WorkingWidth(it, camera.width, camera.height));
  result.stage_times.push_back({"prepare", MsSince(t0)});

  // The verification's level, prepared only for queries that need it.
  const auto keep_best_supported = [&](const Rigid3d& prior,
                                       const std::vector<std::pair<Rigid3d, const char*>>& candidates) {
    IterationOptions support_level;
    support_level.width = options.support_width;
    return impl_->KeepBestSupported(level_at(WorkingWidth(support_level, camera.width, camera.height)), prior,
                                    candidates, options, arena, &result);
  };

  // Initial particles, dealt to the priors in turn.
  const int num_priors = int(usable.size());
  const int num_particles = std::max(options.num_particles, num_priors);
  std::vector<Rigid3d> particles(num_particles);
  std::vector<int> particle_prior(num_particles);
  for (int m = 0; m < num_particles; ++m) {
    particle_prior[m] = m % num_priors;
    const Rigid3d& prior = usable[particle_prior[m]].second;
    const IterationOptions& first = options.iterations.front();
    particles[m] = options.keep_unperturbed_prior && m < num_priors
                       ? prior
                       : PerturbPose(prior, first.translation_range, first.rotation_range_deg,
                                     options.perturbation_frame, MixSeed(options.seed, 0, m, 2));
  }

  if (options.appearance_embedding == AppearanceEmbedding::kBestAtPrior) {
    t0 = Clock::now();
    const QueryLevel& first = levels.at(WorkingWidth(options.iterations.front(), camera.width, camera.height));
    result.appearance_row = impl_->BestAppearanceRow(first, usable.front().second, options, arena);
    options.render.appearance_index = result.appearance_row;
    result.stage_times.push_back({"appearance_row", MsSince(t0)});
  }
  const int render_threads = num_particles == 1 ? options.num_threads : 1;
  StageMs stage_sum;
  std::vector<ParticleOutcome> outcomes;
  // The latest iteration in which some particle found a pose: when a finer
  // iteration finds none (the map's errors exceed its threshold in pixels,
  // or its perturbations left the basin), its coarser estimate is still far
  // better than the prior.
  std::vector<ParticleOutcome> solved_outcomes;
  int solved_iteration = -1;
  for (std::size_t n = 0; n < options.iterations.size(); ++n) {
    const IterationOptions& it = options.iterations[n];
    const QueryLevel& level = levels.at(WorkingWidth(it, camera.width, camera.height));
    const auto iteration_start = Clock::now();
    outcomes.assign(num_particles, {});
    arena.execute([&] {
      tbb::parallel_for(0, num_particles, [&](int m) {
        outcomes[m] = impl_->RunParticle(level, particles[m], it, options, render_threads,
                                         MixSeed(options.seed, n, m, 1));
      });
    });
    result.stage_times.push_back({"iteration_" + std::to_string(n + 1), MsSince(iteration_start)});

    // Weights, in particle order (deterministic).
    double total_score = 0;
    for (ParticleOutcome& o : outcomes) total_score += o.trace.score;
    for (int m = 0; m < num_particles; ++m) {
      ParticleOutcome& o = outcomes[m];
      o.trace.iteration = int(n);
      o.trace.particle = m;
      o.trace.prior_index = usable[particle_prior[m]].first;
      o.trace.weight = total_score > 0 ? o.trace.score / total_score : 0.0;
      stage_sum.render += o.ms.render;
      stage_sum.match += o.ms.match;
      stage_sum.lift += o.ms.lift;
      stage_sum.pnp += o.ms.pnp;
      stage_sum.score += o.ms.score;
      result.particles.push_back(o.trace);
    }
    if (std::any_of(outcomes.begin(), outcomes.end(), [](const ParticleOutcome& o) { return o.trace.solved; }))
      solved_outcomes = outcomes, solved_iteration = int(n);
    if (n + 1 == options.iterations.size()) break;

    // Resample and perturb for the next iteration; the best particle enters
    // it unperturbed when keep_unperturbed_prior is set (elitism).
    std::vector<double> weights(num_particles);
    for (int m = 0; m < num_particles; ++m) weights[m] = outcomes[m].trace.weight;
    const int best = int(std::max_element(weights.begin(), weights.end()) - weights.begin());
    const std::vector<int> picked = SystematicResample(weights, num_particles, MixSeed(options.seed, n, 0, 3));
    const IterationOptions& next = options.iterations[n + 1];
    std::vector<Rigid3d> next_particles(num_particles);
    std::vector<int> next_prior(num_particles);
    for (int m = 0; m < num_particles; ++m) {
      const int source = options.keep_unperturbed_prior && m == 0 ? best : picked[m];
      next_prior[m] = particle_prior[source];
      const Rigid3d& pose = outcomes[source].trace.refined_cam_from_world;
      next_particles[m] = options.keep_unperturbed_prior && m == 0
                              ? pose
                              : PerturbPose(pose, next.translation_range, next.rotation_range_deg,
                                            options.perturbation_frame, MixSeed(options.seed, n + 1, m, 2));
    }
    particles = std::move(next_particles);
    particle_prior = std::move(next_prior);
  }
  result.stage_times.push_back({"render", stage_sum.render});
  result.stage_times.push_back({"match", stage_sum.match});
  result.stage_times.push_back({"lift", stage_sum.lift});
  result.stage_times.push_back({"pnp", stage_sum.pnp});
  result.stage_times.push_back({"score", stage_sum.score});

  // The final pose from the solved particles of the last iteration, or of
  // the latest one that had any.
  std::string last_failure;
  {
    std::map<std::string, int> reasons;
    for (const ParticleOutcome& o : outcomes)
      if (!o.trace.solved) ++reasons[o.trace.failure];
    if (!reasons.empty())
      last_failure = std::max_element(reasons.begin(), reasons.end(), [](const auto& a, const auto& b) {
                       return a.second < b.second;
                     })->first;
  }
  if (solved_iteration < 0) {
    const std::string reason =
        "no particle found a pose (" + std::to_string(num_particles) + " tried): " + last_failure;
    if (!options.photometric_fallback) return fail(reason);
    result.reason = reason;
    // Adopted, the aligned pose is an estimate without PnP evidence.
    const Rigid3d prior = result.cam_from_world;
    bool adopted = impl_->PhotometricFallback(undistorted, pinhole, options, arena, &result);
    if (adopted && options.verify_low_confidence &&
        keep_best_supported(prior, {{result.cam_from_world, "photometric"}}) == 0) {
      result.cam_from_world = prior;
      result.pose_source = PoseSource::kPrior;
      adopted = false;
    }
    result.status = adopted ? QueryStatus::kLowConfidence : QueryStatus::kFailed;
    if (!dropped.empty()) result.reason += "; " + dropped;
    result.stage_times.push_back({"total", MsSince(total_start)});
    return result;
  }
  const bool fell_back = solved_iteration + 1 != int(options.iterations.size());
  outcomes = std::move(solved_outcomes);
  std::vector<int> solved;
  for (int m = 0; m < num_particles; ++m)
    if (outcomes[m].trace.solved) solved.push_back(m);
  int best = solved.front();
  for (int m : solved)
    if (outcomes[m].trace.score > outcomes[best].trace.score) best = m;
  const ParticleOutcome& winner = outcomes[best];
  result.prior_index = winner.trace.prior_index;
  result.num_inliers = winner.pnp.num_inliers;
  result.score = winner.trace.score;
  result.covariance = winner.pnp.covariance;
  result.covariance_valid = winner.pnp.covariance_valid;
  result.cam_from_world = winner.pnp.cam_from_world;
  result.pose_source = PoseSource::kPnp;
  result.correspondences = winner.correspondences;
  if (options.final_pose == FinalPose::kWeightedMean) {
    std::vector<Rigid3d> poses;
    std::vector<double> weights;
    for (int m : solved) {
      poses.push_back(outcomes[m].pnp.cam_from_world);
      weights.push_back(outcomes[m].trace.weight);
    }
    if (std::accumulate(weights.begin(), weights.end(), 0.0) > 0)
      result.cam_from_world = WeightedMeanPose(poses, weights);
  }

  // `ok` is earned by evidence.
  std::ostringstream why;
  double centre_sigma = 0, rotation_sigma_deg = 0;
  if (result.covariance_valid) CovarianceSigmas(result.covariance, &centre_sigma, &rotation_sigma_deg);
  if (result.num_inliers < options.ok_min_inliers) {
    why << "only " << result.num_inliers << " inliers (ok needs " << options.ok_min_inliers << ")";
  } else if (!result.covariance_valid) {
    why << "the pose covariance is not available (degenerate geometry)";
  } else if (centre_sigma > options.ok_max_centre_sigma) {
    why << "camera centre sigma " << centre_sigma << " exceeds " << options.ok_max_centre_sigma;
  } else if (rotation_sigma_deg > options.ok_max_rotation_sigma_deg) {
    why << "rotation sigma " << rotation_sigma_deg << " deg exceeds " << options.ok_max_rotation_sigma_deg;
  }
  if (fell_back) {
    // A finer iteration that finds nothing is evidence against the pose.
    if (!why.str().empty()) why << "; ";
    why << "iteration " << options.iterations.size() << " found no pose (" << last_failure << "), the pose is iteration "
        << solved_iteration + 1 << "'s";
  }
  result.reason = why.str();
  result.status = why.str().empty() ? QueryStatus::kOk : QueryStatus::kLowConfidence;
  if (result.status != QueryStatus::kOk) {
    // The particle's pose, should it outlast the aligned one.
    const Rigid3d particle_pose = result.cam_from_world;
    const PoseSource particle_source = result.pose_source;
    const Eigen::Matrix<double, 6, 6> particle_covariance = result.covariance;
    const bool particle_covariance_valid = result.covariance_valid;
    const bool adopted =
        options.photometric_fallback && impl_->PhotometricFallback(undistorted, pinhole, options, arena, &result);
    if (options.verify_low_confidence) {
      // The prior the final particle descends from.
      const Rigid3d& prior = std::find_if(usable.begin(), usable.end(), [&](const auto& p) {
                               return p.first == result.prior_index;
                             })->second;
      std::vector<std::pair<Rigid3d, const char*>> candidates = {{particle_pose, "particle"}};
      if (adopted) candidates.push_back({result.cam_from_world, "photometric"});
      const int kept = keep_best_supported(prior, candidates);
      if (kept == 0) {
        result.status = QueryStatus::kFailed;
        result.cam_from_world = prior;
        result.pose_source = PoseSource::kPrior;
        result.covariance_valid = false;
        result.correspondences.clear();
      } else if (kept == 1 && adopted) {
        // The particle's pose is better supported than the aligned one.
        result.cam_from_world = particle_pose;
        result.pose_source = particle_source;
        result.covariance = particle_covariance;
        result.covariance_valid = particle_covariance_valid;
      }
    }
  }
  if (!dropped.empty()) result.reason += (result.reason.empty() ? "" : "; ") + dropped;
  result.stage_times.push_back({"total", MsSince(total_start)});
  return result;
}

}  // namespace ugs
