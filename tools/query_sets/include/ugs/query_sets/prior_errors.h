// Real pose-prior error distributions: the GS-CPR coarse poses (ACE, GLACE,
// Marepo, DFNet) joined with the pseudo ground truth, and drawing priors with
// those errors for scenes that have no prior model of their own
// (docs/queries.md, "Priors from real error distributions").
//
// The error of a prior is E = T_prior * T_gt^-1 (both cam_from_world): the
// rigid motion from the true camera's frame to the prior camera's frame. Its
// rotation is dR = R_prior R_gt^T; its translation is -dR * dc with
// dc = R_gt (c_prior - c_gt), the centre offset in the true camera's frame.
// Neither depends on where the world's origin or axes are, so E transfers to
// any other scene and pose: T_prior_new = E' * T_gt_new, where E' is E with its
// translation scaled by s. The new prior then has the same rotation angle and
// a centre s * |c_prior - c_gt| from the truth, in the same direction relative
// to the camera (forward, sideways, up).
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "ugs/formats/pose.h"

namespace ugs {

// One line of a pose text file: "name qw qx qy qz tx ty tz [numbers...]",
// cam_from_world (world-to-camera, COLMAP convention).
struct PoseLine {
  std::string name;  // as written
  Rigid3d cam_from_world;
  std::vector<double> extra;  // ACE/GLACE: rot_err_deg trans_err_m inliers; pgt: f
  int line = 0;               // 1-based, for messages
};

// GS-CPR coarse pose files and visloc pgt files. Blank lines and lines
// starting with '#' are skipped. FormatError naming the file, line and field
// on fewer than 8 fields, a field that is not a number, a bad quaternion
// (queries.h: kQuaternionNormTolerance) or a duplicate normalised name.
std::vector<PoseLine> ReadPoseLines(const std::string& path);

// The key names are joined on: "./" and a leading "data/" (12-Scenes' image
// folder) dropped, '/' and '_' replaced by '-'. So ACE's
// "seq-03-frame-000000.color.png", DFNet's and the pgt's
// "seq-03/frame-000000.color.png" meet, as do Cambridge's "seq2_frame00001.png"
// and "seq2/frame00001.png", and 12-Scenes' "data/frame-000000.color.jpg" and
// "frame-000000.color.jpg".
std::string NormalizeImageName(const std::string& name);

struct PriorError {
  std::string name;          // normalised image name
  Rigid3d prior_from_truth;  // E; identity when !has_direction
  double rotation_deg = 0;   // angle of dR
  double translation_m = 0;  // |c_prior - c_gt|
  // false: only the two magnitudes are known (from an estimator's own error
  // columns, where no ground-truth pose is available); the rotation axis and
  // the centre's direction are then drawn uniformly on the sphere.
  bool has_direction = true;
};

PriorError MakePriorError(const std::string& name, const Rigid3d& prior_cam_from_world,
                          const Rigid3d& truth_cam_from_world);

struct PriorJoin {
  std::vector<PriorError> errors;  // in the order of the priors
  std::size_t priors = 0, truths = 0;
  std::vector<std::string> unmatched_priors;  // names with no ground truth
};

// Joins by NormalizeImageName; a truth without a prior is simply unused.
PriorJoin JoinPriorsWithTruth(const std::vector<PoseLine>& priors, const std::vector<PoseLine>& truths);

// The magnitudes from ACE's / GLACE's columns: extra[0] rotation error (deg),
// extra[1] translation error (m). std::invalid_argument naming the line when
// a line has fewer than two extra numbers or a negative one.
std::vector<PriorError> PriorErrorsFromColumns(const std::vector<PoseLine>& priors);

// How well errors computed against the truth reproduce a file's own error
// columns (ACE, GLACE: rot_err_deg trans_err_m), over the joined images.
struct ErrorColumnCheck {
  std::size_t compared = 0;
  double max_translation_diff_m = 0, max_rotation_diff_deg = 0;
  double median_translation_diff_m = 0, median_rotation_diff_deg = 0;
};
ErrorColumnCheck CheckErrorColumns(const std::vector<PoseLine>& priors, const std::vector<PoseLine>& truths);

struct ErrorStats {
  std::size_t count = 0;
  double median_translation_m = 0, p90_translation_m = 0, max_translation_m = 0;
  double median_rotation_deg = 0, p90_rotation_deg = 0, max_rotation_deg = 0;
};

// Median as numpy's, p90 by linear interpolation (numpy's default).
ErrorStats ComputeErrorStats(const std::vector<PriorError>& errors);

// What the errors were measured against.
enum class ErrorReference {
  kPseudoGroundTruth,   // visloc pgt/sfm: full errors
  kReferenceEstimator,  // other estimators' poses (Cambridge, no ground truth here): full, biased by their error
  kErrorColumns,        // the estimator's own error columns: magnitudes only
};
const char* ErrorReferenceName(ErrorReference reference);  // "pgt", "reference-estimator", "error-columns"

// A coarse pose file of ../shared/data/priors (prior_catalog.h).
struct PriorSource {
  std::string estimator;   // folder name: "ace", "dfnet", ...
  std::string dataset;     // "7Scenes_pgt", "12Scenes_pgt", "Cambridge"
  std::string scene;       // "chess", "apt1_living", "KingsCollege"
  std::string prior_path;  // the coarse pose file
  std::string truth_path;  // the pgt test file; empty where there is none
};

struct PriorErrorDistribution {
  std::string estimator;  // "dfnet"
  std::string dataset;    // "7Scenes_pgt", "12Scenes_pgt", "Cambridge"
  std::string scene;      // empty: every scene of the dataset
  ErrorReference reference = ErrorReference::kPseudoGroundTruth;
  std::string reference_note;  // human-readable: which file or estimator
  std::vector<PriorError> errors;
  // The files the errors came from, and each error's index into them (a
  // dataset's scenes pooled: one source per scene).
  std::vector<PriorSource> sources;
  std::vector<int> source_of_error;

  ErrorStats Stats() const { return ComputeErrorStats(errors); }
  // "dfnet/7Scenes_pgt/chess" or "dfnet/7Scenes_pgt"
  std::string Label() const;
};

struct DrawOptions {
  double translation_scale = 1.0;  // s: scales E's translation (and so the centre offset)
  uint64_t seed = 0;
  std::string Validate() const;
};

// T_prior = E' * T_truth with E' = error with its translation scaled by s.
// For a magnitude-only error the axis and direction come from random_key.
Rigid3d ApplyPriorError(const PriorError& error, const Rigid3d& truth_cam_from_world, double translation_scale,
                        uint64_t random_key);

struct DrawnPrior {
  Rigid3d cam_from_world;
  std::size_t error_index = 0;  // into distribution.errors
};

// Draws one of the distribution's errors uniformly and applies it. The choice
// is a pure function of (seed, query_index, draw_index): the same for any
// order or thread count. std::invalid_argument on an empty distribution or
// invalid options.
DrawnPrior DrawPrior(const PriorErrorDistribution& distribution, const Rigid3d& truth_cam_from_world,
                     uint64_t query_index, uint64_t draw_index, const DrawOptions& options);

// A stand-in for machines without the shared data (a fresh clone): count
// magnitude-only errors, translation and rotation log-normal about the given
// medians with log-sigma 0.8 (p90 about 2.8x the median, as DFNet's 7-Scenes
// errors: 5.8 cm median, 26.6 cm p90), directions drawn at application.
// Labelled "synthetic/lognormal".
inline constexpr const char* kSyntheticPriorSpec = "synthetic";
PriorErrorDistribution SyntheticPriorErrors(double median_translation_m, double median_rotation_deg,
                                            std::size_t count, uint64_t seed);

// No error at all: every prior is its query's ground truth. The
// self-consistency check (docs/localization.md, "Imperfect maps"): training
// photos localized from the very poses the map was trained with, which a
// perfect localizer hands back. Labelled "exact/truth".
inline constexpr const char* kExactPriorSpec = "exact";
PriorErrorDistribution ExactPriorErrors();

}  // namespace ugs
