// Pose errors, recalls and the evaluation report of a ResultSet against the
// ground truth of its QuerySet (docs/queries.md, "Evaluation").
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <string>
#include <utility>
#include <vector>

#include "ugs/formats/queries.h"
#include "ugs/formats/results.h"

namespace ugs {

struct PoseError {
  double translation_m = 0;  // distance between the camera centres
  double rotation_deg = 0;   // angle of R_est R_gt^T
};

// Both poses cam_from_world. The angle comes from the quaternion
// (2 atan2(|v|, |w|)), accurate down to 1e-8 degrees where acos of the trace
// would lose everything below ~1e-6.
PoseError ComputePoseError(const Rigid3d& estimate_cam_from_world, const Rigid3d& truth_cam_from_world);

struct RecallThreshold {
  double translation_m;
  double rotation_deg;
  // "10cm/5deg"
  std::string Label() const;
};

// 10 cm / 5 deg, 5 cm / 5 deg, 2 cm / 2 deg, 1 cm / 1 deg (GS-CPR's and
// UGS-Loc's tables).
std::vector<RecallThreshold> DefaultRecallThresholds();

// "0.5cm/0.2deg", "10cm/5deg" or "0.1m/5deg" (the Label() layout); a list
// separated by commas. Throws std::invalid_argument naming the item that is
// not of that form or not positive.
std::vector<RecallThreshold> ParseRecallThresholds(const std::string& text);

// Strictly below both bounds, as GS-CPR's and ACE's evaluation scripts count.
bool WithinThreshold(const PoseError& error, const RecallThreshold& threshold);

// Farther from the truth than the prior, in translation or in rotation
// (either error larger by more than 1e-9 m or deg, rounding): what a refined
// pose must never be when it is `ok`.
bool FartherThanPrior(const PoseError& pose, const PoseError& prior);

// The error of an estimate in its covariance's parameters (ugs/pnp/absolute_pose.h):
// the rotation as the left perturbation in the camera frame taking the
// estimate to the truth (R_truth = Exp(dw) R_estimate, radians) and the
// camera centre's offset in the world (c_truth - c_estimate).
Eigen::Matrix<double, 6, 1> CovarianceFrameError(const Rigid3d& estimate_cam_from_world,
                                                 const Rigid3d& truth_cam_from_world);

// The quantile of the chi-square distribution with 6 degrees of freedom:
// the squared Mahalanobis radius of a 6-D Gaussian's `level` ellipsoid
// (0.95: 12.59). Throws std::invalid_argument outside (0, 1).
double ChiSquare6Quantile(double level);

// One row per query, in the order of the QuerySet.
struct EvalRow {
  std::string name;
  bool has_ground_truth = false;
  bool found = false;                         // R.json holds a result of this name
  QueryStatus status = QueryStatus::kFailed;  // meaningful when found
  // Of the returned pose, whatever its status; infinite when not found,
  // meaningless without ground truth.
  PoseError error;
  bool has_prior = false;
  PoseError prior_error;  // of the query's first prior (top-1), when it has one
  // Of the prior the result descends from (its prior_index; else the first),
  // and whether the returned pose, not the prior itself, is farther off.
  PoseError own_prior_error;
  bool farther_than_prior = false;
  int num_inliers = 0;
  // e^T C^-1 e of the error in the result's covariance (CovarianceFrameError);
  // negative without a covariance or ground truth.
  double mahalanobis_sq = -1;
};

// Accuracy of one set of poses over the queries with ground truth.
struct EvalStats {
  std::size_t evaluated = 0;  // queries that enter the statistics
  // Medians over all evaluated queries: a missing result counts as an
  // infinite error, a failed one with the pose it returned.
  double median_translation_m = 0;
  double median_rotation_deg = 0;
  // Fraction in [0, 1], one per threshold. A missing or failed result is a
  // miss; ok and low-confidence poses count when within the threshold.
  std::vector<double> recall;
};

struct EvalCounts {
  std::size_t queries = 0;
  std::size_t with_ground_truth = 0;
  std::size_t results = 0;            // in the ResultSet
  std::size_t results_missing = 0;    // queries without a result
  std::size_t results_unmatched = 0;  // results whose name is no query's
  std::size_t ok = 0, low_confidence = 0, failed = 0;  // over matched results
  // Where the matched results' poses came from (R.json pose_source).
  std::size_t from_pnp = 0, from_photometric = 0, from_prior = 0, from_retrieval = 0;
  // Matched results refined from a retrieval view (R.json retrieved_view),
  // whatever their pose_source; and of them, the ok ones.
  std::size_t from_retrieved_view = 0, ok_from_retrieved_view = 0;
  std::size_t with_prior = 0;         // queries with ground truth and >= 1 prior
  // Of the results with ground truth and a prior whose pose is not the prior
  // itself: those farther from the truth than their prior (FartherThanPrior),
  // the ok ones, and the ok ones refined from a retrieved view.
  std::size_t refined_farther_than_prior = 0;
  std::size_t ok_farther_than_prior = 0;
  std::size_t ok_from_retrieved_view_farther_than_prior = 0;
};

// Is the covariance honest? Over the ok results with a covariance and
// ground truth: the share whose error lies inside the covariance's ellipsoid
// of each level (e^T C^-1 e <= ChiSquare6Quantile(level)); a calibrated
// covariance puts `level` of them inside.
struct CovarianceCalibration {
  std::size_t poses = 0;
  std::vector<double> levels;  // 0.5, 0.68, 0.8, 0.9, 0.95, 0.99
  std::vector<double> inside;  // fraction in [0, 1] per level
  // median of e^T C^-1 e (5.35 for a calibrated covariance); 0 without poses
  double median_mahalanobis_sq = 0;
};

struct EvalReport {
  std::string config;  // from the ResultSet
  std::string map;
  std::vector<RecallThreshold> thresholds;
  EvalCounts counts;
  EvalStats refined;  // the returned poses
  // The first prior of every query with ground truth and a prior (what the
  // localizer started from); evaluated = counts.with_prior, no prior missing.
  EvalStats prior;
  CovarianceCalibration calibration;
  std::vector<EvalRow> rows;
  std::vector<std::string> unmatched_results;
  // Cost: total_seconds from the ResultSet, divided by the number of results;
  // per stage the median over the results that report it, in first-seen order.
  double total_seconds = 0;
  double seconds_per_result = 0;
  std::vector<StageTime> median_stage_ms;
};

// std::invalid_argument on duplicate query or result names, or an empty or
// invalid threshold list.
EvalReport Evaluate(const QuerySet& queries, const ResultSet& results,
                    const std::vector<RecallThreshold>& thresholds = DefaultRecallThresholds());

// Human-readable: counts, prior vs refined medians (cm, deg) and recalls (%),
// timings, and the ten worst queries by translation error (all rows are in
// the JSON).
std::string FormatEvalTable(const EvalReport& report);
// {"format": "ugs-eval", "version": 1, ...}: every field of the report, errors
// in metres and degrees, recall as fractions; infinities written as null.
std::string EvalReportJson(const EvalReport& report);
// One column per labelled report (and a first "prior" column from the first
// report when it has priors): counts, medians, recalls, time per query. The
// reports must share their thresholds (std::invalid_argument otherwise).
std::string FormatSideBySide(const std::vector<std::pair<std::string, EvalReport>>& labelled);

}  // namespace ugs
