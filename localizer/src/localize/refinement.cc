#include "refinement.h"

#include <tbb/parallel_for.h>
#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <map>
#include <numeric>
#include <sstream>

#include "ugs/localize/appearance.h"
#include "ugs/localize/particles.h"
#include "ugs/retrieval/retrieval.h"

namespace ugs::localize_internal {
namespace {

// 1-sigma of the camera centre along its worst direction, and of the rotation.
void CovarianceSigmas(const Eigen::Matrix<double, 6, 6>& covariance, double* centre, double* rotation_deg) {
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> c(covariance.bottomRightCorner<3, 3>());
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> r(covariance.topLeftCorner<3, 3>());
  *centre = std::sqrt(std::max(c.eigenvalues().maxCoeff(), 0.0));
  *rotation_deg = std::sqrt(std::max(r.eigenvalues().maxCoeff(), 0.0)) * 180.0 / M_PI;
}

void AddTo(StageMs& sum, const StageMs& ms) {
  sum.render += ms.render;
  sum.match += ms.match;
  sum.lift += ms.lift;
  sum.pnp += ms.pnp;
  sum.score += ms.score;
}

}  // namespace

Refinement::Refinement(const Localizer::Impl& impl, const Image& image, const PinholeCamera& camera,
                       const std::vector<IndexedPrior>& usable, const LocalizeOptions& options,
                       tbb::task_arena& arena, LocalizeResult* result)
    : impl_(impl),
      camera_(camera),
      usable_(usable),
      options_(options),
      arena_(arena),
      result_(result),
      levels_(image, camera, *impl.matcher) {}

int Refinement::LevelWidth(const IterationOptions& it) const {
  return WorkingWidth(it, camera_.width, camera_.height);
}

int Refinement::ParticlesIn(std::size_t n) const {
  const int own = options_.iterations[n].num_particles;
  const int count = own > 0 ? own : options_.num_particles;
  return n == 0 ? std::max(count, int(usable_.size())) : count;
}

void Refinement::Run() {
  Prepare();
  DealParticles();
  PickAppearanceRow();
  RunIterations();
  AddStageSums();
  if (solved_iteration_ < 0) return NoParticleSolved();
  AdoptWinner();
  if (result_->status != QueryStatus::kOk) ShortOfOk();
}

// The photo at every iteration's width (the undistortion was done by
// levels_' constructor, in the same stage).
void Refinement::Prepare() {
  const auto start = Clock::now();
  for (const IterationOptions& it : options_.iterations) levels_.At(LevelWidth(it));
  result_->stage_times.push_back({"prepare", MsSince(start)});
}

// Initial particles, dealt to the priors in turn.
void Refinement::DealParticles() {
  const int num_priors = int(usable_.size());
  const int count = ParticlesIn(0);
  particles_.resize(count);
  particle_prior_.resize(count);
  const IterationOptions& first = options_.iterations.front();
  for (int m = 0; m < count; ++m) {
    particle_prior_[m] = m % num_priors;
    const Rigid3d& prior = usable_[particle_prior_[m]].second;
    particles_[m] = options_.keep_unperturbed_prior && m < num_priors
                        ? prior
                        : PerturbPose(prior, first.translation_range, first.rotation_range_deg,
                                      options_.perturbation_frame, MixSeed(options_.seed, 0, m, 2));
  }
}

void Refinement::PickAppearanceRow() {
  if (options_.appearance_embedding != AppearanceEmbedding::kBestAtPrior) return;
  const auto start = Clock::now();
  const QueryLevel& first = levels_.At(LevelWidth(options_.iterations.front()));
  result_->appearance_row = impl_.BestAppearanceRow(first, usable_.front().second, options_, arena_);
  options_.render.appearance_index = result_->appearance_row;
  result_->stage_times.push_back({"appearance_row", MsSince(start)});
}

void Refinement::RunIterations() {
  for (std::size_t n = 0; n < options_.iterations.size(); ++n) {
    const IterationOptions& it = options_.iterations[n];
    const QueryLevel& level = levels_.At(LevelWidth(it));
    const int count = int(particles_.size());
    const int render_threads = count == 1 ? options_.num_threads : 1;
    const auto start = Clock::now();
    outcomes_.assign(count, {});
    arena_.execute([&] {
      tbb::parallel_for(0, count, [&](int m) {
        outcomes_[m] = impl_.RunParticle(level, particles_[m], it, options_, render_threads,
                                         MixSeed(options_.seed, n, m, 1));
      });
    });
    result_->stage_times.push_back({"iteration_" + std::to_string(n + 1), MsSince(start)});

    // Weights, in particle order (deterministic).
    double total_score = 0;
    for (const ParticleOutcome& o : outcomes_) total_score += o.trace.score;
    for (int m = 0; m < count; ++m) {
      ParticleOutcome& o = outcomes_[m];
      o.trace.iteration = int(n);
      o.trace.particle = m;
      o.trace.prior_index = usable_[particle_prior_[m]].first;
      o.trace.weight = total_score > 0 ? o.trace.score / total_score : 0.0;
      AddTo(stage_sum_, o.ms);
      result_->particles.push_back(o.trace);
    }
    if (std::any_of(outcomes_.begin(), outcomes_.end(), [](const ParticleOutcome& o) { return o.trace.solved; }))
      solved_outcomes_ = outcomes_, solved_iteration_ = int(n);
    if (n + 1 < options_.iterations.size()) Resample(n);
  }
  last_failure_ = CommonestFailure();
}

// Resample and perturb for iteration n + 1 (its own particle count); the
// best particle enters it unperturbed when keep_unperturbed_prior is set
// (elitism).
void Refinement::Resample(std::size_t n) {
  std::vector<double> weights(outcomes_.size());
  for (std::size_t m = 0; m < outcomes_.size(); ++m) weights[m] = outcomes_[m].trace.weight;
  const int best = int(std::max_element(weights.begin(), weights.end()) - weights.begin());
  const int count = ParticlesIn(n + 1);
  const std::vector<int> picked = SystematicResample(weights, count, MixSeed(options_.seed, n, 0, 3));
  const IterationOptions& next = options_.iterations[n + 1];
  std::vector<Rigid3d> next_particles(count);
  std::vector<int> next_prior(count);
  for (int m = 0; m < count; ++m) {
    const bool elite = options_.keep_unperturbed_prior && m == 0;
    const int source = elite ? best : picked[m];
    next_prior[m] = particle_prior_[source];
    const Rigid3d& pose = outcomes_[source].trace.refined_cam_from_world;
    next_particles[m] = elite ? pose
                              : PerturbPose(pose, next.translation_range, next.rotation_range_deg,
                                            options_.perturbation_frame, MixSeed(options_.seed, n + 1, m, 2));
  }
  particles_ = std::move(next_particles);
  particle_prior_ = std::move(next_prior);
}

void Refinement::AddStageSums() {
  result_->stage_times.push_back({"render", stage_sum_.render});
  result_->stage_times.push_back({"match", stage_sum_.match});
  result_->stage_times.push_back({"lift", stage_sum_.lift});
  result_->stage_times.push_back({"pnp", stage_sum_.pnp});
  result_->stage_times.push_back({"score", stage_sum_.score});
}

// The commonest failure among the last iteration's unsolved particles.
std::string Refinement::CommonestFailure() const {
  std::map<std::string, int> reasons;
  for (const ParticleOutcome& o : outcomes_)
    if (!o.trace.solved) ++reasons[o.trace.failure];
  if (reasons.empty()) return {};
  return std::max_element(reasons.begin(), reasons.end(), [](const auto& a, const auto& b) {
           return a.second < b.second;
         })->first;
}

const Rigid3d& Refinement::PriorOf(int prior_index) const {
  return std::find_if(usable_.begin(), usable_.end(), [&](const IndexedPrior& p) {
           return p.first == prior_index;
         })->second;
}

int Refinement::Verify(const Rigid3d& prior, const std::vector<std::pair<Rigid3d, const char*>>& candidates) {
  IterationOptions support_level;
  support_level.width = options_.support_width;
  return impl_.KeepBestSupported(levels_.At(LevelWidth(support_level)), prior, candidates, options_, arena_,
                                 result_);
}

// No particle of any iteration found a pose: the photometric fallback from
// the prior, verified, or `failed`.
void Refinement::NoParticleSolved() {
  result_->status = QueryStatus::kFailed;
  result_->reason = "no particle found a pose (" + std::to_string(outcomes_.size()) + " tried): " + last_failure_;
  if (!options_.photometric_fallback) return;
  // Adopted, the aligned pose is an estimate without PnP evidence.
  const Rigid3d prior = result_->cam_from_world;
  bool adopted =
      impl_.PhotometricFallback(levels_.undistorted(), levels_.pinhole(), options_, arena_, result_);
  if (adopted && options_.verify_low_confidence && Verify(prior, {{result_->cam_from_world, "photometric"}}) == 0) {
    result_->cam_from_world = prior;
    result_->pose_source = PoseSource::kPrior;
    adopted = false;
  }
  result_->status = adopted ? QueryStatus::kLowConfidence : QueryStatus::kFailed;
}

// The final pose from the solved particles of the last iteration, or of the
// latest one that had any; its status from its evidence.
void Refinement::AdoptWinner() {
  std::vector<int> solved;
  for (int m = 0; m < int(solved_outcomes_.size()); ++m)
    if (solved_outcomes_[m].trace.solved) solved.push_back(m);
  int best = solved.front();
  for (int m : solved)
    if (solved_outcomes_[m].trace.score > solved_outcomes_[best].trace.score) best = m;
  const ParticleOutcome& winner = solved_outcomes_[best];
  result_->prior_index = winner.trace.prior_index;
  result_->num_inliers = winner.pnp.num_inliers;
  result_->score = winner.trace.score;
  result_->covariance = winner.pnp.covariance;
  result_->covariance_valid = winner.pnp.covariance_valid;
  result_->cam_from_world = winner.pnp.cam_from_world;
  result_->pose_source = PoseSource::kPnp;
  result_->correspondences = winner.correspondences;
  if (options_.final_pose == FinalPose::kWeightedMean) {
    std::vector<Rigid3d> poses;
    std::vector<double> weights;
    for (int m : solved) {
      poses.push_back(solved_outcomes_[m].pnp.cam_from_world);
      weights.push_back(solved_outcomes_[m].trace.weight);
    }
    if (std::accumulate(weights.begin(), weights.end(), 0.0) > 0)
      result_->cam_from_world = WeightedMeanPose(poses, weights);
  }
  InflateCovariance();
  result_->reason = MissingEvidence();
  result_->status = result_->reason.empty() ? QueryStatus::kOk : QueryStatus::kLowConfidence;
}

void Refinement::InflateCovariance() {
  const auto start = Clock::now();
  const QueryLevel& level = levels_.At(LevelWidth(options_.iterations.back()));
  RenderOptions render_options = options_.render;
  render_options.num_threads = options_.num_threads;
  RenderResult render;
  arena_.execute([&] {
    impl_.renderers.Borrow()->Render(impl_.map.model, level.camera, result_->cam_from_world, render_options, &render);
  });
  const double min_alpha = options_.lifting.min_alpha > 0 ? options_.lifting.min_alpha : 0.5;
  result_->render_zncc = CoveredZncc(level.image, ImageFromRender(render), render.alpha, min_alpha);
  const double zncc = std::clamp(result_->render_zncc, 0.0, 1.0);
  result_->covariance *=
      options_.covariance_inflation * std::exp(options_.covariance_inflation_zncc_slope * (1.0 - zncc));
  result_->stage_times.push_back({"zncc", MsSince(start)});
}

// `ok` is earned by evidence: empty when the pose has it, else what it lacks.
std::string Refinement::MissingEvidence() const {
  std::ostringstream why;
  double centre_sigma = 0, rotation_sigma_deg = 0;
  if (result_->covariance_valid) CovarianceSigmas(result_->covariance, &centre_sigma, &rotation_sigma_deg);
  if (result_->num_inliers < options_.ok_min_inliers) {
    why << "only " << result_->num_inliers << " inliers (ok needs " << options_.ok_min_inliers << ")";
  } else if (!result_->covariance_valid) {
    why << "the pose covariance is not available (degenerate geometry)";
  } else if (centre_sigma > options_.ok_max_centre_sigma) {
    why << "camera centre sigma " << centre_sigma << " exceeds " << options_.ok_max_centre_sigma;
  } else if (rotation_sigma_deg > options_.ok_max_rotation_sigma_deg) {
    why << "rotation sigma " << rotation_sigma_deg << " deg exceeds " << options_.ok_max_rotation_sigma_deg;
  }
  if (solved_iteration_ + 1 != int(options_.iterations.size())) {
    // A finer iteration that finds nothing is evidence against the pose.
    if (!why.str().empty()) why << "; ";
    why << "iteration " << options_.iterations.size() << " found no pose (" << last_failure_
        << "), the pose is iteration " << solved_iteration_ + 1 << "'s";
  }
  return why.str();
}

// A particle's pose short of `ok`: the photometric fallback may align it
// further; with verify_low_confidence the better supported of the two is
// kept only where it beats the prior's support, else the query fails with
// the prior.
void Refinement::ShortOfOk() {
  const Rigid3d particle_pose = result_->cam_from_world;
  const PoseSource particle_source = result_->pose_source;
  const Eigen::Matrix<double, 6, 6> particle_covariance = result_->covariance;
  const bool particle_covariance_valid = result_->covariance_valid;
  const bool adopted = options_.photometric_fallback &&
                       impl_.PhotometricFallback(levels_.undistorted(), levels_.pinhole(), options_, arena_, result_);
  if (!options_.verify_low_confidence) return;
  std::vector<std::pair<Rigid3d, const char*>> candidates = {{particle_pose, "particle"}};
  if (adopted) candidates.push_back({result_->cam_from_world, "photometric"});
  const int kept = Verify(PriorOf(result_->prior_index), candidates);
  if (kept == 0) {
    result_->status = QueryStatus::kFailed;
    result_->cam_from_world = PriorOf(result_->prior_index);
    result_->pose_source = PoseSource::kPrior;
    result_->covariance_valid = false;
    result_->correspondences.clear();
  } else if (kept == 1 && adopted) {
    // The particle's pose is better supported than the aligned one.
    result_->cam_from_world = particle_pose;
    result_->pose_source = particle_source;
    result_->covariance = particle_covariance;
    result_->covariance_valid = particle_covariance_valid;
  }
}

void Refinement::RunFromRetrieval(const Localizer::Impl& impl, const Image& image, const PinholeCamera& camera,
                                  const LocalizeOptions& options, tbb::task_arena& arena, LocalizeResult* result,
                                  const Rigid3d* caller_prior) {
  const RetrievalIndex& index = impl.map.retrieval;
  const auto start = Clock::now();
  const std::vector<RetrievedView> top = Retrieve(index, QueryDescriptor(index, image, camera), options.retrieval_top_k);
  const double retrieval_ms = MsSince(start);
  std::vector<IndexedPrior> priors;
  for (std::size_t i = 0; i < top.size(); ++i) priors.emplace_back(int(i), index.views[top[i].view].cam_from_world);
  *result = LocalizeResult{};
  result->cam_from_world = priors.front().second;
  result->prior_index = 0;
  Refinement refinement(impl, image, camera, priors, options, arena, result);
  refinement.Run();
  if (caller_prior != nullptr && result->status == QueryStatus::kOk && options.verify_low_confidence &&
      refinement.Verify(*caller_prior, {{result->cam_from_world, "retrieved"}}) == 0)
    result->status = QueryStatus::kLowConfidence;
  const int rank = result->prior_index >= 0 ? result->prior_index : 0;
  result->retrieved_view = top[rank].view;
  result->retrieved_view_name = index.views[top[rank].view].name;
  result->prior_index = -1;
  if (result->pose_source == PoseSource::kPrior) result->pose_source = PoseSource::kRetrieval;
  result->stage_times.insert(result->stage_times.begin(), StageTime{"retrieval", retrieval_ms});
}

}  // namespace ugs::localize_internal
