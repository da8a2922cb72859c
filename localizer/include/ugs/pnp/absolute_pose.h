// Robust absolute pose from 2D-3D correspondences.
//
// EstimateAbsolutePoseUpnp: the uncertainty-guided PnP-RANSAC of UGS-Loc
// (method-notes sections 1, 2, 7) built as a LO-RANSAC in PoseLib's style:
// minimal samples drawn without replacement with probability ~ s_i =
// exp(-beta Ubar_i) + epsilon, P3P (Lambda Twist) or EPnP hypotheses, a
// weighted consensus score, the exact without-replacement stopping rule on
// the weighted inlier ratio, local optimisation (truncated-loss LM with a
// shrinking threshold) at each new best and each promising hypothesis, a
// final s_i-weighted robust LM refinement and the 6x6 pose covariance.
// beta = 0 (or no uncertainty) is plain LO-RANSAC.
//
// EstimateAbsolutePoseOpenCv: the GS-CPR baseline, cv::solvePnPRansac.
//
// Both are single-threaded and deterministic for a seed; see docs/pnp.md.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "ugs/formats/camera.h"
#include "ugs/formats/pose.h"
#include "ugs/pnp/refinement.h"

namespace ugs {

struct PnpCorrespondences {
  std::vector<Eigen::Vector2d> points2D;  // undistorted pixels, pixel centres at integers
  std::vector<Eigen::Vector3d> points3D_in_world;
  std::vector<double> uncertainty;  // optional raw per-correspondence U (any scale); empty = flat
};

enum class MinimalSolver { kP3P, kEPnP };

// kWeightedInlierSum: score = sum of s_i over the inliers (the paper's),
// ties broken by the MSAC cost. kWeightedMsac: cost = sum_i s_i min(e_i^2,
// thr^2), lower is better (PoseLib's MSAC with the sampling weights).
enum class ScoringMethod { kWeightedInlierSum, kWeightedMsac };

// Per-point weights of the final refinement (times its robust loss): the
// paper's s_i, or 1 (also tried: the posterior inlier probability with s_i as
// prior, which measured worse; docs/pnp.md).
enum class RefinementWeighting { kUniform, kSamplingWeight };

struct UpnpRansacOptions {
  // Inlier if the squared reprojection error <= max_reprojection_error^2 (px)
  // and the point is in front of the camera.
  double max_reprojection_error = 1.0;
  // At least this many samples even when the stopping rule is satisfied
  // sooner: an early lucky best cannot end the search (~50 us).
  int min_iterations = 50;
  // A cap, not a budget: the stopping rule ends the search long before it
  // unless no good hypothesis has turned up. An iteration costs ~1 us at
  // N = 500, so 10000 (PoseLib: 100000) is 10 ms, and at 85 % outliers
  // (P(all-inlier P3P sample) ~ 0.002 with depth errors) it leaves a miss
  // at e^-17 where 2000 left it at 1-3 % (docs/pnp.md).
  int max_iterations = 10000;
  double confidence = 0.99;
  MinimalSolver solver = MinimalSolver::kP3P;
  // 0: the solver's minimum (P3P 3, EPnP 6 as the released code). P3P with
  // more: the extra points must be inliers of a hypothesis (a cheap
  // pre-test); EPnP: at least 5.
  int sample_size = 0;
  double beta = 2.0;
  double epsilon = 1e-3;
  double percentile_low = 5;
  double percentile_high = 95;
  ScoringMethod scoring = ScoringMethod::kWeightedMsac;
  // Truncated-loss, s_i-weighted LM over all correspondences at 8, 4, 2 and
  // 1 times the threshold, each time a new best hypothesis appears and for
  // any hypothesis with more points within 8x the threshold than every one
  // optimised before (kept when it scores better).
  bool local_optimization = true;
  int local_optimization_iterations = 10;  // LM iterations per stage
  // s_i-weighted robust LM of the best hypothesis on the points within
  // clamp(3 sigma, thr, refinement_threshold_factor * thr), sigma the noise
  // estimated from the inliers; repeated while that set changes.
  bool final_refinement = true;
  RobustLoss refinement_loss = RobustLoss::kHuber;
  // px; 0: from sigma, the loss's 95 %-efficiency constant (Huber 1.345
  // sigma, Cauchy 2.385 sigma, truncated 3 sigma).
  double refinement_loss_scale = 0;
  double refinement_threshold_factor = 1.5;
  RefinementWeighting refinement_weighting = RefinementWeighting::kSamplingWeight;
  int refinement_iterations = 50;
  // The fewest inliers a pose is reported with (and the fewest valid
  // correspondences a call needs, at least the sample size). 12, not 6: on
  // pure outliers the best pose gathers up to 7 chance inliers at N = 4096
  // (docs/pnp.md).
  int min_inliers = 12;
  std::uint64_t seed = 0;

  // Empty when valid, else a sentence naming the field and value.
  std::string Validate() const;
  int EffectiveSampleSize() const;
};

struct AbsolutePoseResult {
  bool success = false;
  std::string failure_reason;  // empty on success
  Rigid3d cam_from_world;
  std::vector<char> inlier_mask;  // one per input correspondence
  int num_inliers = 0;
  int num_valid_correspondences = 0;  // finite, within range (the rest are never inliers)
  double weighted_inlier_ratio = 0;   // sum s_i over inliers / sum s_i
  int num_iterations = 0;
  int num_local_optimizations = 0;
  double rms_reprojection_error = 0;  // px, over inliers
  // (delta_rotation [rad, axis-angle, left perturbation in the CAMERA frame:
  // R' = Exp(dw) R], delta_centre [camera centre in the WORLD frame]) from
  // the final Jacobian over the refinement set, noise variance estimated from
  // its residuals (corrected for the threshold truncation); see
  // PoseCovariance and docs/pnp.md.
  Eigen::Matrix<double, 6, 6> covariance = Eigen::Matrix<double, 6, 6>::Zero();
  bool covariance_valid = false;
  double noise_sigma_px = 0;  // the sigma the covariance was scaled with
  double time_ms = 0;
};

// Only the camera's fx, fy, cx, cy are used (points2D are undistorted).
// Never throws for bad data: returns success = false with a reason.
AbsolutePoseResult EstimateAbsolutePoseUpnp(const PinholeCamera& camera, const PnpCorrespondences& correspondences,
                                            const UpnpRansacOptions& options);

// The GS-CPR baseline, exactly what GS-CPR calls:
// cv::solvePnPRansac(flags, iterationsCount, reprojectionError, confidence).
struct OpenCvRansacOptions {
  int flags = 1;  // cv::SOLVEPNP_EPNP; also SOLVEPNP_ITERATIVE, _P3P, _AP3P, _SQPNP, USAC_*
  int iterations = 2000;
  double max_reprojection_error = 1.0;
  double confidence = 0.99;

  std::string Validate() const;
};

// Short name of an OpenCV PnP flag ("EPNP", "USAC_MAGSAC", ...).
std::string OpenCvPnpFlagName(int flags);

AbsolutePoseResult EstimateAbsolutePoseOpenCv(const PinholeCamera& camera, const PnpCorrespondences& correspondences,
                                              const OpenCvRansacOptions& options);

}  // namespace ugs
