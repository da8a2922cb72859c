#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <chrono>
#include <vector>

#include "ugs/pnp/absolute_pose.h"
#include "ugs/fixtures/synthetic_pnp.h"

namespace ugs {
namespace {

UpnpRansacOptions BenchOptions() {
  UpnpRansacOptions o;
  o.max_reprojection_error = 2.0;
  o.max_iterations = 2000;
  return o;
}

SyntheticPnpProblem Problem(double outliers, std::uint64_t seed, bool depth_errors = false, int n = 500) {
  SyntheticPnpOptions po;
  po.num_points = n;
  po.outlier_ratio = outliers;
  po.depth_errors = depth_errors;
  po.seed = seed;
  return MakeSyntheticPnpProblem(po);
}

// Worst over the problems of each call: max_rotation_deg, max_centre_m
// (metres); each call's figures are 3-4x the worst measured over its seeds.
void ExpectRecovers(double outliers, MinimalSolver solver, int problems, double max_rotation_deg,
                    double max_centre_m) {
  for (int k = 0; k < problems; ++k) {
    const SyntheticPnpProblem p = Problem(outliers, 100 + k);
    UpnpRansacOptions o = BenchOptions();
    o.solver = solver;
    const auto start = std::chrono::steady_clock::now();
    const AbsolutePoseResult r = EstimateAbsolutePoseUpnp(p.camera, p.correspondences, o);
    const double wall_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
    ASSERT_TRUE(r.success) << "outliers " << outliers << " problem " << k << ": " << r.failure_reason;
    EXPECT_LT(RotationErrorDegrees(r.cam_from_world, p.cam_from_world), max_rotation_deg) << k;
    EXPECT_LT(CentreError(r.cam_from_world, p.cam_from_world), max_centre_m) << k;
    // The inliers are nearly all true inliers, and most true inliers are in.
    int true_positive = 0, true_inliers = 0;
    for (std::size_t i = 0; i < p.is_inlier.size(); ++i) {
      true_positive += r.inlier_mask[i] && p.is_inlier[i];
      true_inliers += p.is_inlier[i];
    }
    EXPECT_EQ(r.num_inliers, std::count(r.inlier_mask.begin(), r.inlier_mask.end(), 1));
    // Uniform outliers land within 2 px of their projection with odds ~4e-5
    // each (measured: no false inlier over every seed), so at most one.
    EXPECT_GE(true_positive, r.num_inliers - 1) << k;
    // A 2 px threshold on 1 px noise per coordinate keeps P(Rayleigh(1) < 2)
    // = 1 - e^-2 = 0.865 of the true inliers; a binomial 4-sigma band
    // (measured 0.81-0.86, within 1.3 sigma).
    const double keep = 1.0 - std::exp(-2.0);
    EXPECT_NEAR(static_cast<double>(true_positive) / true_inliers, keep,
                4.0 * std::sqrt(keep * (1 - keep) / true_inliers))
        << k;
    // 1 px Gaussian noise per coordinate, inliers cut at 2 px: the rms of a
    // Rayleigh(1) radius truncated at 2 is sqrt(2 (1 - 3 e^-2) / (1 - e^-2))
    // = 1.172 px (measured 1.21-1.23: a few near-threshold outliers join).
    EXPECT_NEAR(r.rms_reprojection_error, 1.172, 0.15) << k;
    // The weights do not single out the inliers here (no depth errors), so
    // the weighted ratio is about the kept fraction of the correspondences,
    // (1 - outliers) 0.865: measured within 0.02 of it.
    EXPECT_NEAR(r.weighted_inlier_ratio, (1.0 - outliers) * keep, 0.06) << k;
    EXPECT_GT(r.num_iterations, 0);
    // The reported time is the call's own: positive, and within the wall
    // time measured around it.
    EXPECT_GT(r.time_ms, 0.0);
    EXPECT_LE(r.time_ms, wall_ms);
  }
}

// Measured worst over the seeds: 0.049 deg / 0.15 cm.
TEST(UpnpRansac, RecoversThePoseAtHalfOutliers) { ExpectRecovers(0.5, MinimalSolver::kP3P, 10, 0.15, 0.005); }

// Measured worst: 0.088 deg / 0.33 cm.
TEST(UpnpRansac, RecoversThePoseAt85PercentOutliers) { ExpectRecovers(0.85, MinimalSolver::kP3P, 8, 0.3, 0.012); }

// Measured worst: 0.028 deg / 0.10 cm.
TEST(UpnpRansac, EpnpSolverRecoversThePoseAtModerateOutliers) {
  ExpectRecovers(0.3, MinimalSolver::kEPnP, 3, 0.1, 0.004);
}

TEST(UpnpRansac, StopsEarlyWithFewOutliers) {
  const SyntheticPnpProblem p = Problem(0.1, 7);
  UpnpRansacOptions o = BenchOptions();
  o.min_iterations = 0;
  const AbsolutePoseResult r = EstimateAbsolutePoseUpnp(p.camera, p.correspondences, o);
  ASSERT_TRUE(r.success) << r.failure_reason;
  // ~78 % usable inliers: a handful of samples reach 0.99 confidence.
  EXPECT_LT(r.num_iterations, 20);
  EXPECT_GE(r.num_local_optimizations, 1);
}

TEST(UpnpRansac, SameSeedSameOutput) {
  const SyntheticPnpProblem p = Problem(0.7, 8, true);
  UpnpRansacOptions o = BenchOptions();
  const AbsolutePoseResult a = EstimateAbsolutePoseUpnp(p.camera, p.correspondences, o);
  const AbsolutePoseResult b = EstimateAbsolutePoseUpnp(p.camera, p.correspondences, o);
  ASSERT_TRUE(a.success);
  EXPECT_EQ(a.cam_from_world.rotation.coeffs(), b.cam_from_world.rotation.coeffs());
  EXPECT_EQ(a.cam_from_world.translation, b.cam_from_world.translation);
  EXPECT_EQ(a.inlier_mask, b.inlier_mask);
  EXPECT_EQ(a.num_iterations, b.num_iterations);
  EXPECT_EQ(a.covariance, b.covariance);
  // Another seed draws other samples but ends on the same inlier set, so
  // the final refinement gives the same pose (measured: 0 deg apart).
  o.seed = 1;
  const AbsolutePoseResult c = EstimateAbsolutePoseUpnp(p.camera, p.correspondences, o);
  ASSERT_TRUE(c.success);
  EXPECT_LT(RotationErrorDegrees(a.cam_from_world, c.cam_from_world), 1e-3);
}

// beta = 0 makes every weight exp(0) + epsilon, exactly what no uncertainty
// gives: plain LO-RANSAC, bit for bit.
TEST(UpnpRansac, BetaZeroIsIdenticalToNoUncertainty) {
  for (const double outliers : {0.5, 0.85}) {
    const SyntheticPnpProblem p = Problem(outliers, 9, true);
    UpnpRansacOptions o = BenchOptions();
    o.beta = 0;
    const AbsolutePoseResult with = EstimateAbsolutePoseUpnp(p.camera, p.correspondences, o);
    PnpCorrespondences flat = p.correspondences;
    flat.uncertainty.clear();
    o.beta = 2;
    const AbsolutePoseResult without = EstimateAbsolutePoseUpnp(p.camera, flat, o);
    ASSERT_TRUE(with.success && without.success);
    EXPECT_EQ(with.cam_from_world.rotation.coeffs(), without.cam_from_world.rotation.coeffs());
    EXPECT_EQ(with.cam_from_world.translation, without.cam_from_world.translation);
    EXPECT_EQ(with.inlier_mask, without.inlier_mask);
    EXPECT_EQ(with.num_iterations, without.num_iterations);
    EXPECT_EQ(with.weighted_inlier_ratio, without.weighted_inlier_ratio);
    // And beta = 2 with the uncertainty really differs.
    const AbsolutePoseResult guided = EstimateAbsolutePoseUpnp(p.camera, p.correspondences, o);
    EXPECT_NE(guided.cam_from_world.translation, with.cam_from_world.translation);
  }
}

// Where the uncertainty marks wrong depths that stay near the threshold
// (40 % of the inliers, in 4 patches, 1-5 % too near or too far: biased
// inliers rather than outliers), weighting by s_i removes much of their pull:
// on the same 40 problems the median camera-centre error is 22 % lower than
// with beta = 0 and 29 of 40 are better (docs/pnp.md: 0.14 against 0.19 cm
// over the bench's 50).
TEST(UpnpRansac, UncertaintyHelpsOnBiasedDepths) {
  std::vector<double> guided, plain;
  int wins = 0;
  const int problems = 40;
  for (int k = 0; k < problems; ++k) {
    SyntheticPnpOptions po;
    po.outlier_ratio = 0.5;
    po.depth_errors = true;
    po.depth_error_fraction = 0.4;
    po.depth_error_min = 0.01;
    po.depth_error_max = 0.05;
    po.seed = 300 + k;
    const SyntheticPnpProblem p = MakeSyntheticPnpProblem(po);
    UpnpRansacOptions o = BenchOptions();
    o.beta = 2;
    const AbsolutePoseResult with = EstimateAbsolutePoseUpnp(p.camera, p.correspondences, o);
    o.beta = 0;
    const AbsolutePoseResult without = EstimateAbsolutePoseUpnp(p.camera, p.correspondences, o);
    ASSERT_TRUE(with.success && without.success);
    guided.push_back(CentreError(with.cam_from_world, p.cam_from_world));
    plain.push_back(CentreError(without.cam_from_world, p.cam_from_world));
    wins += guided.back() < plain.back();
  }
  std::sort(guided.begin(), guided.end());
  std::sort(plain.begin(), plain.end());
  EXPECT_LT(guided[problems / 2], 0.9 * plain[problems / 2]);
  EXPECT_GE(wins, problems * 6 / 10);
}

TEST(UpnpRansac, InlierSumScoringAlsoRecovers) {
  const SyntheticPnpProblem p = Problem(0.7, 10, true);
  UpnpRansacOptions o = BenchOptions();
  o.scoring = ScoringMethod::kWeightedInlierSum;
  const AbsolutePoseResult r = EstimateAbsolutePoseUpnp(p.camera, p.correspondences, o);
  ASSERT_TRUE(r.success) << r.failure_reason;
  EXPECT_LT(RotationErrorDegrees(r.cam_from_world, p.cam_from_world), 0.15);  // measured 0.037 deg
}

}  // namespace
}  // namespace ugs
