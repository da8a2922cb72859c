// One query's refinement (Localizer::Refine), step by step: prepare the
// photo's levels, deal the particles to the priors, run the iterations
// (render, match, lift, solve, score; resample, perturb), take the final
// pose, grade its evidence, and fall back or verify where it is short of
// `ok`. Internal to the Localizer; one object per Refine call.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "localizer_impl.h"

namespace ugs::localize_internal {

// A prior as Refine uses it: its index in the caller's list and the pose.
using IndexedPrior = std::pair<int, Rigid3d>;

class Refinement {
 public:
  // usable: the valid priors (at least one); result already holds the
  // first of them. Runs inside the caller's arena (options.num_threads).
  Refinement(const Localizer::Impl& impl, const Image& image, const PinholeCamera& camera,
             const std::vector<IndexedPrior>& usable, const LocalizeOptions& options, tbb::task_arena& arena,
             LocalizeResult* result);

  // Fills the result but its "total" stage and the dropped-prior note.
  void Run();

  // A refinement from the poses of the map's retrieval views nearest the
  // photo (docs/retrieval.md) into *result (reset first): prior_index -1,
  // retrieved_view the view the final particle came from. With
  // caller_prior (the rescue of a prior that ended short of `ok`), an `ok`
  // pose must also be better supported than that prior, as any pose that
  // replaces a prior's result (verify_low_confidence): else it is
  // low_confidence, with the counts in its reason.
  static void RunFromRetrieval(const Localizer::Impl& impl, const Image& image, const PinholeCamera& camera,
                               const LocalizeOptions& options, tbb::task_arena& arena, LocalizeResult* result,
                               const Rigid3d* caller_prior = nullptr);

 private:
  void Prepare();
  void DealParticles();
  void PickAppearanceRow();
  void RunIterations();
  void Resample(std::size_t n);
  void AddStageSums();
  std::string CommonestFailure() const;
  void NoParticleSolved();
  void AdoptWinner();
  // The winner's covariance, inflated by how well the map renders the photo
  // at the pose (LocalizeOptions::covariance_inflation*).
  void InflateCovariance();
  std::string MissingEvidence() const;
  void ShortOfOk();
  // KeepBestSupported at the verification's level.
  int Verify(const Rigid3d& prior, const std::vector<std::pair<Rigid3d, const char*>>& candidates);
  const Rigid3d& PriorOf(int prior_index) const;
  int LevelWidth(const IterationOptions& it) const;
  // Particles in iteration n (IterationOptions::num_particles, else
  // LocalizeOptions'), at least one per prior in the first.
  int ParticlesIn(std::size_t n) const;

  const Localizer::Impl& impl_;
  const PinholeCamera& camera_;
  const std::vector<IndexedPrior>& usable_;
  LocalizeOptions options_;  // copied: the appearance row chosen goes into its renders
  tbb::task_arena& arena_;
  LocalizeResult* result_;
  QueryLevels levels_;

  std::vector<Rigid3d> particles_;  // of the iteration about to run
  std::vector<int> particle_prior_;  // index into usable_
  StageMs stage_sum_;
  std::vector<ParticleOutcome> outcomes_;  // of the last iteration run
  // The latest iteration in which some particle found a pose: when a finer
  // iteration finds none (the map's errors exceed its threshold in pixels,
  // or its perturbations left the basin), its coarser estimate is still far
  // better than the prior.
  std::vector<ParticleOutcome> solved_outcomes_;
  int solved_iteration_ = -1;
  std::string last_failure_;
};

}  // namespace ugs::localize_internal
