#include "ugs/localize/localize_options.h"

#include <algorithm>

#include <cmath>
#include <sstream>
#include <stdexcept>

namespace ugs {

const char* PerturbationFrameName(PerturbationFrame frame) {
  return frame == PerturbationFrame::kWorld ? "world" : "camera-centre";
}

const char* PnpEstimatorName(PnpEstimator estimator) {
  return estimator == PnpEstimator::kOpenCvEpnp ? "opencv-epnp" : "upnp";
}

PnpEstimator ParsePnpEstimator(const std::string& name) {
  for (PnpEstimator e : {PnpEstimator::kOpenCvEpnp, PnpEstimator::kUpnp})
    if (name == PnpEstimatorName(e)) return e;
  throw std::invalid_argument("the PnP estimator must be opencv-epnp or upnp, got \"" + name + "\"");
}

const char* ParticleScoreName(ParticleScore score) {
  switch (score) {
    case ParticleScore::kPaperEq2: return "paper-eq2";
    case ParticleScore::kConfidenceSum: return "confidence-sum";
    case ParticleScore::kInlierWeight: return "inlier-weight";
    case ParticleScore::kSsim4: return "ssim4";
  }
  return "?";
}

const char* FinalPoseName(FinalPose pose) {
  return pose == FinalPose::kBestParticle ? "best-particle" : "weighted-mean";
}

FinalPose ParseFinalPose(const std::string& name) {
  for (FinalPose pose : {FinalPose::kBestParticle, FinalPose::kWeightedMean})
    if (name == FinalPoseName(pose)) return pose;
  throw std::invalid_argument("the final pose must be best-particle or weighted-mean, got \"" + name + "\"");
}

const char* AppearanceUseName(AppearanceUse use) {
  switch (use) {
    case AppearanceUse::kNone: return "none";
    case AppearanceUse::kMatching: return "match";
    case AppearanceUse::kScoring: return "score";
    case AppearanceUse::kBoth: return "both";
  }
  return "?";
}

const char* AppearanceEmbeddingName(AppearanceEmbedding embedding) {
  return embedding == AppearanceEmbedding::kMean ? "mean" : "best-at-prior";
}

AppearanceEmbedding ParseAppearanceEmbedding(const std::string& name) {
  for (AppearanceEmbedding e : {AppearanceEmbedding::kMean, AppearanceEmbedding::kBestAtPrior})
    if (name == AppearanceEmbeddingName(e)) return e;
  throw std::invalid_argument("the appearance embedding must be mean or best-at-prior, got \"" + name + "\"");
}

AppearanceUse ParseAppearanceUse(const std::string& name) {
  for (AppearanceUse use : {AppearanceUse::kNone, AppearanceUse::kMatching, AppearanceUse::kScoring, AppearanceUse::kBoth})
    if (name == AppearanceUseName(use)) return use;
  throw std::invalid_argument("appearance adaptation must be none, match, score or both, got \"" + name + "\"");
}

namespace {

// The fields of the sub-options that the localizer sets itself: a value
// other than their default would be silently replaced, so it is refused.
std::string OwnedFieldsLeftAlone(const LocalizeOptions& o) {
  std::ostringstream error;
  const auto owned_threshold = [&](const char* name, double value, double default_value) {
    if (value != default_value && value != o.max_reprojection_error)
      error << name << ".max_reprojection_error is " << value << " but the localizer uses max_reprojection_error ("
            << o.max_reprojection_error << ") for both estimators: set that one";
  };
  owned_threshold("upnp", o.upnp.max_reprojection_error, UpnpRansacOptions{}.max_reprojection_error);
  if (error.str().empty())
    owned_threshold("opencv", o.opencv.max_reprojection_error, OpenCvRansacOptions{}.max_reprojection_error);
  if (!error.str().empty()) return error.str();
  if (o.upnp.seed != 0)
    return "upnp.seed is " + std::to_string(o.upnp.seed) +
           " but the localizer seeds each particle's RANSAC from seed: set that one";
  if (o.render.num_threads != 0)
    return "render.num_threads is " + std::to_string(o.render.num_threads) +
           " but the localizer's renders take their threads from num_threads: set that one";
  if (!(o.photometric.render == RenderOptions{}))
    return "photometric.render is not at its default, but the photometric fallback renders with render: set that one";
  return {};
}

}  // namespace

std::string LocalizeOptions::Validate() const {
  std::ostringstream error;
  if (num_particles < 1 || num_particles > 4096) {
    error << "num_particles must be in [1, 4096], got " << num_particles;
  } else if (iterations.empty() || iterations.size() > 64) {
    error << "iterations must hold 1 to 64 entries, got " << iterations.size();
  } else if (!(max_reprojection_error > 0) || !std::isfinite(max_reprojection_error)) {
    error << "max_reprojection_error must be positive, got " << max_reprojection_error;
  } else if (max_correspondences < 0) {
    error << "max_correspondences must be >= 0 (0: all), got " << max_correspondences;
  } else if (ok_min_inliers < 0) {
    error << "ok_min_inliers must be >= 0, got " << ok_min_inliers;
  } else if (!(ok_max_centre_sigma > 0) || !(ok_max_rotation_sigma_deg > 0)) {
    error << "ok_max_centre_sigma and ok_max_rotation_sigma_deg must be positive, got " << ok_max_centre_sigma
          << " and " << ok_max_rotation_sigma_deg;
  } else if (!(covariance_inflation > 0) || !std::isfinite(covariance_inflation)) {
    error << "covariance_inflation must be positive, got " << covariance_inflation;
  } else if (!(covariance_inflation_zncc_slope >= 0) || !(covariance_inflation_zncc_slope <= 50)) {
    error << "covariance_inflation_zncc_slope must be in [0, 50], got " << covariance_inflation_zncc_slope;
  } else if (num_threads < 0) {
    error << "num_threads must be >= 0 (0: TBB's default), got " << num_threads;
  } else if (std::string e = appearance.Validate(); !e.empty()) {
    error << "appearance: " << e;
  } else if (std::string e = render.Validate(); !e.empty()) {
    error << "render: " << e;
  } else if (support_width < 16 || support_width > 16384) {
    error << "support_width must be in [16, 16384], got " << support_width;
  } else if (!(support_radius_px > 0) || !std::isfinite(support_radius_px)) {
    error << "support_radius_px must be positive, got " << support_radius_px;
  } else if (min_support < 0) {
    error << "min_support must be >= 0, got " << min_support;
  } else if (retrieval_top_k < 1 || retrieval_top_k > 64) {
    error << "retrieval_top_k must be in [1, 64], got " << retrieval_top_k;
  }
  if (!error.str().empty()) return error.str();
  for (std::size_t i = 0; i < iterations.size(); ++i) {
    const IterationOptions& it = iterations[i];
    if (it.width < 0 || it.width > 16384) {
      error << "iterations[" << i << "].width must be in [0, 16384] (0: the query's), got " << it.width;
    } else if (it.num_particles < 0 || it.num_particles > 4096) {
      error << "iterations[" << i << "].num_particles must be in [0, 4096] (0: num_particles), got "
            << it.num_particles;
    } else if (!(it.translation_range >= 0) || !std::isfinite(it.translation_range)) {
      error << "iterations[" << i << "].translation_range must be finite and >= 0, got " << it.translation_range;
    } else if (!(it.rotation_range_deg >= 0) || !(it.rotation_range_deg <= 180)) {
      error << "iterations[" << i << "].rotation_range_deg must be in [0, 180], got " << it.rotation_range_deg;
    }
    if (!error.str().empty()) return error.str();
  }
  if (std::string e = OwnedFieldsLeftAlone(*this); !e.empty()) return e;
  if (std::string e = lifting.Validate(); !e.empty()) return e;
  if (std::string e = upnp.Validate(); !e.empty()) return "upnp: " + e;
  if (std::string e = opencv.Validate(); !e.empty()) return "opencv: " + e;
  if (std::string e = render.Validate(); !e.empty()) return "render: " + e;
  if (std::string e = photometric.Validate(); !e.empty()) return "photometric: " + e;
  return {};
}

namespace {

// GS-CPR: one render at the prior at the query's resolution, matches lifted
// with the alpha-normalised expected depth wherever there is any, OpenCV EPnP
// RANSAC with 2000 iterations.
LocalizeOptions GsCpr(int iterations) {
  LocalizeOptions o;
  o.num_particles = 1;
  IterationOptions it;
  it.width = 0;
  it.translation_range = 0;
  it.rotation_range_deg = 0;
  it.estimator = PnpEstimator::kOpenCvEpnp;
  it.score = ParticleScore::kInlierWeight;
  o.iterations.assign(std::max(iterations, 1), it);
  o.keep_unperturbed_prior = true;
  o.final_pose = FinalPose::kBestParticle;
  o.lifting.depth = LiftingDepth::kExpected;
  o.lifting.min_alpha = 0;
  o.lifting.border_margin = 0;
  o.max_correspondences = 0;
  return o;
}

// n iterations (2 when n <= 0): the first at 256 px with the first ranges,
// the others at 512 px with the later ones, all with the same estimator and
// score.
std::vector<IterationOptions> CoarseToFine(int n, double first_translation, double first_rotation_deg,
                                           double later_translation, double later_rotation_deg, ParticleScore score) {
  std::vector<IterationOptions> iterations(n > 0 ? n : 2);
  for (std::size_t i = 0; i < iterations.size(); ++i) {
    IterationOptions& it = iterations[i];
    it.width = i == 0 ? 256 : 512;
    it.translation_range = i == 0 ? first_translation : later_translation;
    it.rotation_range_deg = i == 0 ? first_rotation_deg : later_rotation_deg;
    it.estimator = PnpEstimator::kUpnp;
    it.score = score;
  }
  return iterations;
}

// The paper (Sec. 3-4): 8 particles, 2 iterations at 256 then 512 px, 10 cm
// then 1 cm and 0.01 deg of uniform noise, UPnP with EPnP hypotheses in every
// iteration, Eq. 2 weights, final particles scored by SSIM of a re-render,
// weighted mean.
LocalizeOptions UgsPaper(int iterations) {
  LocalizeOptions o;
  o.num_particles = 8;
  o.iterations = CoarseToFine(iterations, 0.10, 0.01, 0.01, 0.01, ParticleScore::kPaperEq2);
  o.iterations.back().score = ParticleScore::kSsim4;
  o.perturbation_frame = PerturbationFrame::kWorld;
  o.keep_unperturbed_prior = false;
  o.final_pose = FinalPose::kWeightedMean;
  o.lifting.depth = LiftingDepth::kExpected;
  o.lifting.min_alpha = 0;
  o.upnp.solver = MinimalSolver::kEPnP;
  o.upnp.sample_size = 6;
  o.upnp.max_iterations = 1000;
  return o;
}

// The released code (method-notes section 2): iteration 1 is plain OpenCV
// EPnP RANSAC scored by the sum of match confidences; the last runs the
// uncertainty RANSAC (6-point EPnP samples, beta 2, no local optimisation,
// LM on the inliers) and scores by SSIM^4. Its unaligned quaternion mean is
// not reproduced (signs are aligned).
LocalizeOptions UgsRelease(int iterations) {
  LocalizeOptions o = UgsPaper(iterations);
  for (std::size_t i = 0; i + 1 < o.iterations.size(); ++i) {
    o.iterations[i].estimator = PnpEstimator::kOpenCvEpnp;
    o.iterations[i].score = ParticleScore::kConfidenceSum;
  }
  o.upnp.local_optimization = false;
  o.upnp.epsilon = 1e-9;
  o.lifting.border_margin = 3;
  return o;
}

// The project default; docs/localization.md gives the measurements behind it.
LocalizeOptions Default(int iterations) {
  LocalizeOptions o;
  o.num_particles = 8;
  o.iterations = CoarseToFine(iterations, 0.05, 0.5, 0.01, 0.1, ParticleScore::kInlierWeight);
  // The 512 px iterations start within a pixel of the 256 px one's pose:
  // the elite and one perturbed particle do what eight did (fox and
  // snowmiku: the same medians with 8, 4, 2 and 1, at 0.55x the cost for 2;
  // docs/localization.md, "Imperfect maps").
  for (std::size_t i = 1; i < o.iterations.size(); ++i) o.iterations[i].num_particles = 2;
  o.perturbation_frame = PerturbationFrame::kCameraCentre;
  o.keep_unperturbed_prior = true;
  o.final_pose = FinalPose::kBestParticle;
  o.lifting.depth = LiftingDepth::kMedian;
  o.lifting.min_alpha = 0.5;
  // Uniform weights: on every map measured (the built-in scene, fox well and
  // poorly trained) the uncertainty weights (paper beta 2, or 0.5, 1, the
  // released rule) gave no lower median than beta = 0, and usually higher
  // (docs/localization.md, "The uncertainty-guided PnP on fox").
  o.upnp.beta = 0;
  // Where features find too little (a poorly seen region's scrambled
  // texture), the direct alignment still finds the view's layout: +5 points
  // of 5 cm / 5 deg recall on the built-in scene, nothing for `ok` queries.
  o.photometric_fallback = true;
  // A prior far off (the built-in scene's three DFNet priors 27-54 cm, 14-22
  // deg away) leaves its particles without evidence: the map's own views
  // are tried before giving up.
  o.retrieve_when_prior_fails = true;
  return o;
}

}  // namespace

const std::vector<std::string>& LocalizeConfigNames() {
  static const std::vector<std::string> names = {"default", "gscpr", "gscpr-iter", "ugs-paper", "ugs-release"};
  return names;
}

LocalizeOptions NamedLocalizeConfig(const std::string& name, int iterations) {
  if (iterations < 0) throw std::invalid_argument("iterations must be >= 0, got " + std::to_string(iterations));
  if (name == "gscpr") return GsCpr(iterations > 0 ? iterations : 1);
  if (name == "gscpr-iter") return GsCpr(iterations > 0 ? iterations : 2);
  if (name == "ugs-paper") return UgsPaper(iterations);
  if (name == "ugs-release") return UgsRelease(iterations);
  if (name == "default") return Default(iterations);
  std::string known;
  for (const std::string& n : LocalizeConfigNames()) known += (known.empty() ? "" : ", ") + n;
  throw std::invalid_argument("unknown config \"" + name + "\" (known: " + known + ")");
}

void ScaleDistancesToMapUnits(double map_units_per_metre, LocalizeOptions* options) {
  if (!(map_units_per_metre > 0) || !std::isfinite(map_units_per_metre))
    throw std::invalid_argument("map units per metre must be positive and finite, got " +
                                std::to_string(map_units_per_metre));
  const double s = map_units_per_metre;
  for (IterationOptions& it : options->iterations) it.translation_range *= s;
  options->ok_max_centre_sigma *= s;
  options->photometric.search_translation *= s;
  options->photometric.max_translation *= s;
  options->render.near_plane *= s;
}

void EnableUncertaintyWeights(LocalizeOptions* options) { options->upnp.beta = kPaperBeta; }
void DisableUncertaintyWeights(LocalizeOptions* options) { options->upnp.beta = 0; }

void DisableMonteCarloRefinement(LocalizeOptions* options) {
  options->iterations = {options->iterations.back()};
  SetParticles(1, options);
}

void SetParticles(int count, LocalizeOptions* options) {
  options->num_particles = count;
  for (IterationOptions& it : options->iterations) it.num_particles = 0;
}

int WorkingWidth(const IterationOptions& iteration, int query_width, int query_height) {
  if (iteration.width == 0 || query_height <= 0) return query_width;
  const double pixels = double(iteration.width) * std::round(0.75 * iteration.width);
  const int width = int(std::lround(std::sqrt(pixels * query_width / query_height)));
  return std::clamp(width, 1, query_width);
}

}  // namespace ugs
