// Options of the Monte Carlo refinement (method-notes sections 1, 2 and 6)
// and the named configurations that reproduce the paper, the released code
// and the GS-CPR baseline side by side.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "ugs/localize/appearance.h"
#include "ugs/localize/lifting.h"
#include "ugs/localize/photometric_alignment.h"
#include "ugs/pnp/absolute_pose.h"
#include "ugs/render/rasterizer.h"
#include "ugs/render/uncertainty_render.h"

namespace ugs {

// Where particle perturbations act.
enum class PerturbationFrame {
  // The released code: world_from_cam' = [R_noise | t] world_from_cam, so
  // rotation noise also swings the camera centre about the world origin
  // (by |c| * angle: 1.7 mm per 0.01 deg at 10 m).
  kWorld,
  // Rotation about the camera centre, translation of the centre: the noise
  // ranges mean what they say whatever the world origin.
  kCameraCentre,
};

enum class PnpEstimator {
  kOpenCvEpnp,  // GS-CPR: cv::solvePnPRansac(EPnP, 2000 iterations), no uncertainty
  kUpnp,        // the uncertainty-guided LO-RANSAC of ugs/pnp
};

// How a refined particle is weighted before resampling.
enum class ParticleScore {
  kPaperEq2,       // sum over matches of S_i (1 - Ubar_i) (paper Eq. 2)
  kConfidenceSum,  // sum over matches of S_i (the released code's iteration 1)
  kInlierWeight,   // sum over PnP inliers of S_i s_i, s_i the UPnP weight
  kSsim4,          // SSIM(query, re-render at the refined pose)^4 (released, last iteration)
};

// Where a particle's render is mapped to the photo's appearance (exposure,
// white balance: ugs/localize/appearance.h) before it is compared with it.
enum class AppearanceUse {
  kNone,
  kMatching,  // before feature matching
  kScoring,   // before the SSIM score of a re-render (ParticleScore::kSsim4)
  kBoth,
};

// Scaffold-GS maps trained with a per-photo appearance embedding
// (appearance_dim > 0): the row the colour MLP reads for the query, which
// was not a training photo.
enum class AppearanceEmbedding {
  kMean,         // the mean of the training photos' rows (RenderOptions' default)
  kBestAtPrior,  // the row whose render at the first prior matches the photo best:
                 // one render per row at the first iteration's width, each
                 // adapted (gain, offset), ranked by mean absolute difference
};

enum class FinalPose {
  kBestParticle,  // the highest-weighted particle of the last iteration
  kWeightedMean,  // weighted mean on SE(3): centres averaged, quaternions sign-aligned then averaged
};

const char* PerturbationFrameName(PerturbationFrame frame);
const char* PnpEstimatorName(PnpEstimator estimator);
// "opencv-epnp" or "upnp"; throws std::invalid_argument otherwise.
PnpEstimator ParsePnpEstimator(const std::string& name);
const char* ParticleScoreName(ParticleScore score);
const char* FinalPoseName(FinalPose pose);
// "best-particle" or "weighted-mean"; throws std::invalid_argument otherwise.
FinalPose ParseFinalPose(const std::string& name);
const char* AppearanceUseName(AppearanceUse use);
const char* AppearanceEmbeddingName(AppearanceEmbedding embedding);
// "mean" or "best-at-prior"; throws std::invalid_argument otherwise.
AppearanceEmbedding ParseAppearanceEmbedding(const std::string& name);
// "none", "match", "score" or "both"; throws std::invalid_argument otherwise.
AppearanceUse ParseAppearanceUse(const std::string& name);

// One iteration of the refinement: every particle is rendered at `width`,
// matched, lifted, solved and scored.
struct IterationOptions {
  // Render and match size, as a pixel count: that of a 4:3 image this wide
  // (256: 256 x 192). A query of another aspect ratio keeps its ratio and
  // about that many pixels (a 9:16 portrait at 256: 166 x 295), so a portrait
  // photo costs what a landscape one does. Never above the query's own size;
  // 0: the query's own size.
  int width = 256;
  // Particles in this iteration; 0: LocalizeOptions::num_particles. The
  // first iteration has at least one per prior.
  int num_particles = 0;
  // Perturbation applied to each particle before it is refined: uniform in
  // [-r, r] per axis (rotation as Rz Ry Rx of per-axis angles).
  double translation_range = 0.10;   // metres (map units)
  double rotation_range_deg = 0.01;
  PnpEstimator estimator = PnpEstimator::kUpnp;
  ParticleScore score = ParticleScore::kInlierWeight;
};

// LocalizeOptions::covariance_inflation and covariance_inflation_zncc_slope's
// defaults, fitted to the errors of the default's ok poses over fox,
// snowmiku and their imperfect maps (docs/localization.md, "Imperfect maps",
// "Trust"): 95 % of them inside their 95 % ellipsoids, 82-100 % per map;
// fitted on fox alone, they hold 91 % of snowmiku's.
inline constexpr double kCovarianceInflation = 5.5;
inline constexpr double kCovarianceInflationZnccSlope = 10.0;

struct LocalizeOptions {
  // Particles per iteration. With several priors the particles are dealt to
  // them in turn (at least one per prior).
  int num_particles = 8;
  std::vector<IterationOptions> iterations;
  PerturbationFrame perturbation_frame = PerturbationFrame::kCameraCentre;
  // The first particle of each prior keeps the prior unperturbed in the first
  // iteration, so the refinement never starts worse than the deterministic one.
  bool keep_unperturbed_prior = true;
  FinalPose final_pose = FinalPose::kBestParticle;

  LiftingOptions lifting;
  double max_reprojection_error = 1.0;  // px at the iteration's width, both estimators
  // The estimators' own max_reprojection_error must be left at its default
  // (or equal the above), and upnp.seed at 0: the localizer sets them (the
  // seed per particle, from `seed`). Validate refuses other values rather
  // than override them unseen.
  UpnpRansacOptions upnp;
  OpenCvRansacOptions opencv;
  // Only the most confident matches are lifted (the released code: 4096).
  int max_correspondences = 4096;
  UncertaintyComposite uncertainty_composite = UncertaintyComposite::kPaperEq7;
  // Every render of the query's (particles, verification, photometric
  // fallback). render.num_threads must be 0: the threads are num_threads'.
  RenderOptions render;

  // Appearance adaptation of the renders to the photo, and its fit.
  AppearanceUse appearance_use = AppearanceUse::kNone;
  AppearanceOptions appearance;
  // Ignored unless the map has an appearance embedding; kBestAtPrior sets
  // render.appearance_index for the query's every render.
  AppearanceEmbedding appearance_embedding = AppearanceEmbedding::kMean;

  // Evidence an `ok` status needs: enough inliers and a bounded covariance
  // (1-sigma of the camera centre along its worst direction, and of the
  // rotation, read from the calibrated covariance below). Anything less is
  // `low_confidence`. 0.2 deg: an ok pose should beat a good prior (ACE's
  // 7-Scenes median is 0.25 deg); with these bounds 1 of 131 ok poses of the
  // default over fox, snowmiku and their imperfect maps was farther from the
  // truth than its prior (by 1.6 mm, from a prior at the pose's own noise),
  // where 5 cm / 1 deg let 14 of 166 be (docs/localization.md, "Imperfect
  // maps").
  int ok_min_inliers = 30;
  double ok_max_centre_sigma = 0.02;  // metres (map units)
  double ok_max_rotation_sigma_deg = 0.2;
  // The reported covariance is the final PnP's (ugs/pnp/absolute_pose.h)
  // times the variance factor
  //   covariance_inflation * exp(covariance_inflation_zncc_slope * (1 - z)),
  // z the ZNCC of the photo and the render at the returned pose
  // (LocalizeResult::render_zncc, clamped to [0, 1]). The PnP's treats every
  // correspondence's pixel error as independent; between a photo and a
  // render of a trained map they are not (a region of the map drawn a pixel
  // off moves all its matches alike), and the errors on real photos measured
  // 2.5x its sigmas where the map renders the photo well, more where it does
  // not (docs/localization.md, "Imperfect maps", "Trust"). The ok bounds above
  // apply to the inflated covariance. 1 and 0: the PnP's own.
  double covariance_inflation = kCovarianceInflation;
  double covariance_inflation_zncc_slope = kCovarianceInflationZnccSlope;

  // Where the particles' evidence falls short of `ok` (or no particle found
  // a pose), align the render to the photo directly from the best pose so
  // far (ugs/localize/photometric_alignment.h). Kept when the alignment
  // trusts its result; the status is then low_confidence (no PnP evidence).
  // photometric.render must be left at its default: the alignment renders
  // with `render`.
  bool photometric_fallback = false;
  PhotometricAlignmentOptions photometric;

  // A pose without `ok` evidence (a low-confidence particle's, or the
  // photometric fallback's) is returned only where more of the photo's
  // features support it than support the prior: each candidate is rendered
  // at support_width (a pixel count, as IterationOptions::width) and matched,
  // and its support is the number of matches whose photo and render pixels
  // lie within support_radius_px of each other (a right pose puts them on
  // top of each other, with no PnP in between). The best supported candidate
  // wins if it has at least min_support more than the prior (the particle's
  // pose before the aligned one on ties); otherwise the query is `failed`
  // and keeps the prior. On a poorly trained map the
  // unverified poses moved away from the truth (docs/localization.md).
  bool verify_low_confidence = true;
  int support_width = 512;
  double support_radius_px = 2.0;
  int min_support = 12;

  // Priors from the map's retrieval index (docs/retrieval.md; a map without
  // one ignores these). A query without a prior gets the poses of the
  // retrieval_top_k views nearest its photo as priors; with
  // retrieve_when_prior_fails, a query whose priors end without `ok`
  // evidence is refined again from those, and that result replaces the
  // priors' only where it is `ok` (a prior never becomes `ok` unsupported).
  bool retrieve_without_prior = true;
  bool retrieve_when_prior_fails = false;
  int retrieval_top_k = 5;

  // Return the final particle's correspondences and inlier flags
  // (LocalizeResult::correspondences), for pictures and diagnostics. Off by
  // default: every particle then keeps its own until the winner is known.
  bool keep_correspondences = false;

  int num_threads = 0;  // 0: TBB's default
  uint64_t seed = 0;

  std::string Validate() const;
};

// The named configurations:
//   gscpr       one deterministic refinement at the query's resolution (GS-CPR)
//   gscpr-iter  gscpr applied `iterations` times, each result the next prior (GS-CPR^k)
//   ugs-paper   the paper: M = 8, N = 2 (256 then 512 px), UPnP every iteration,
//               Eq. 2 weights, world-frame perturbation, weighted mean
//   ugs-release the released code: OpenCV EPnP and confidence sums first, UPnP
//               (EPnP samples of 6) and SSIM^4 last, world-frame perturbation
//   default     the project default (docs/localization.md says why)
// Throws std::invalid_argument naming an unknown name.
LocalizeOptions NamedLocalizeConfig(const std::string& name, int iterations = 0);

// The options' distances are in metres (the configs are tuned on metric
// maps: 7-Scenes, the built-in scene). For a map in other units (COLMAP's
// arbitrary scale), multiplies every distance by map_units_per_metre: the
// perturbation ranges, the ok bound on the centre's sigma, the photometric
// search and its largest step, the near plane. Angles, pixels and ratios stay.
// Throws std::invalid_argument unless map_units_per_metre is positive and
// finite.
void ScaleDistancesToMapUnits(double map_units_per_metre, LocalizeOptions* options);

// The module ablation (docs/localization.md), on top of a configuration:
// the uncertainty-guided PnP on is the paper's beta (kPaperBeta), off is
// beta = 0 (the same LO-RANSAC, uniform weights); the Monte Carlo
// refinement off is one particle and one iteration, the last one (its
// width, estimator and score).
constexpr double kPaperBeta = 2.0;
void EnableUncertaintyWeights(LocalizeOptions* options);
void DisableUncertaintyWeights(LocalizeOptions* options);
void DisableMonteCarloRefinement(LocalizeOptions* options);
// count particles in every iteration (each iteration's own count cleared):
// ugs-loc --particles and the particle sweep.
void SetParticles(int count, LocalizeOptions* options);

// The working width of an iteration for a query camera of width x height
// (IterationOptions::width): round(sqrt(w * round(3 w / 4) * width / height)),
// at most the query's width; the query's width for 0.
int WorkingWidth(const IterationOptions& iteration, int query_width, int query_height);
const std::vector<std::string>& LocalizeConfigNames();

}  // namespace ugs
