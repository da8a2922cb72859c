#include "ugs/eval/pose_eval.h"

#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <cmath>
#include <limits>
#include <random>
#include <nlohmann/json.hpp>
#include <string>

#include "eval_test_util.h"

namespace ugs {
namespace {

using namespace eval_test;  // Perturbed, SomePose

TEST(PoseEvalTest, ErrorOfConstructedPoses) {
  for (int i = 0; i < 5; ++i) {
    const Rigid3d truth = SomePose(i);
    const Eigen::Vector3d offset(0.03, -0.04, 0.12);  // 13 cm
    const Rigid3d estimate = Perturbed(truth, 2.5, Eigen::Vector3d(1, 2, -1), offset);
    const PoseError error = ComputePoseError(estimate, truth);
    EXPECT_NEAR(error.translation_m, 0.13, 1e-12);
    EXPECT_NEAR(error.rotation_deg, 2.5, 1e-10);
    // Symmetric.
    const PoseError back = ComputePoseError(truth, estimate);
    EXPECT_NEAR(back.translation_m, 0.13, 1e-12);
    EXPECT_NEAR(back.rotation_deg, 2.5, 1e-10);
  }
  // Tiny angles keep their precision (acos of the trace would return 0 here).
  const Rigid3d truth = SomePose(2);
  EXPECT_NEAR(ComputePoseError(Perturbed(truth, 1e-6, Eigen::Vector3d(0, 0, 1), Eigen::Vector3d::Zero()), truth)
                  .rotation_deg,
              1e-6, 1e-13);
  // 180 degrees, and q vs -q.
  EXPECT_NEAR(ComputePoseError(Perturbed(truth, 180, Eigen::Vector3d(0, 1, 0), Eigen::Vector3d::Zero()), truth)
                  .rotation_deg,
              180, 1e-9);
  Rigid3d negated = truth;
  negated.rotation.coeffs() = -negated.rotation.coeffs();
  EXPECT_NEAR(ComputePoseError(negated, truth).rotation_deg, 0, 1e-12);
  // The error is on the camera centre, not on the translation vector: a pure
  // rotation about the centre moves t but not the centre.
  const Rigid3d turned = Perturbed(truth, 10, Eigen::Vector3d(1, 0, 0), Eigen::Vector3d::Zero());
  EXPECT_GT((turned.translation - truth.translation).norm(), 0.1);
  EXPECT_NEAR(ComputePoseError(turned, truth).translation_m, 0, 1e-12);
}

TEST(PoseEvalTest, ThresholdsAreStrictAndDefaultsAreTheBenchmarks) {
  const std::vector<RecallThreshold> defaults = DefaultRecallThresholds();
  ASSERT_EQ(defaults.size(), 4u);
  EXPECT_EQ(defaults[0].Label(), "10cm/5deg");
  EXPECT_EQ(defaults[1].Label(), "5cm/5deg");
  EXPECT_EQ(defaults[2].Label(), "2cm/2deg");
  EXPECT_EQ(defaults[3].Label(), "1cm/1deg");
  EXPECT_TRUE(WithinThreshold({0.0499, 4.99}, {0.05, 5}));
  EXPECT_FALSE(WithinThreshold({0.05, 1}, {0.05, 5}));
  EXPECT_FALSE(WithinThreshold({0.01, 5}, {0.05, 5}));
}

Query MakeQuery(const std::string& name, int pose, double prior_cm, double prior_deg) {
  Query query;
  query.name = name;
  query.image_path = name + ".png";
  query.camera = {640, 480, 525, 525, 319.5, 239.5, {}};
  query.ground_truth = SomePose(pose);
  query.priors.push_back(
      {Perturbed(*query.ground_truth, prior_deg, Eigen::Vector3d(0, 1, 0), Eigen::Vector3d(0.01 * prior_cm, 0, 0)),
       "test"});
  return query;
}

QueryResult MakeResult(const Query& query, QueryStatus status, double cm, double deg) {
  QueryResult result;
  result.name = query.name;
  result.status = status;
  result.cam_from_world =
      Perturbed(*query.ground_truth, deg, Eigen::Vector3d(1, 1, 0), Eigen::Vector3d(0, 0.01 * cm, 0));
  result.num_inliers = 100;
  result.stage_times = {{"render", 10.0 + cm}, {"pnp", 2.0}};
  return result;
}

// Six queries with ground truth (ok, ok, low, failed, missing, ok-but-far),
// one without, and a result naming no query.
struct Fixture {
  QuerySet queries;
  ResultSet results;
  Fixture() {
    const double prior_cm[] = {4, 8, 12, 30, 50, 70};
    for (int i = 0; i < 6; ++i) queries.queries.push_back(MakeQuery(std::string("q").append(std::to_string(i)), i, prior_cm[i], 1.0 + i));
    Query no_truth = MakeQuery("no-truth", 6, 1, 1);
    no_truth.ground_truth.reset();
    queries.queries.push_back(no_truth);
    const auto& q = queries.queries;
    results.config = "test-config";
    results.total_seconds = 14;
    results.results = {MakeResult(q[0], QueryStatus::kOk, 0.5, 0.5),
                       MakeResult(q[1], QueryStatus::kOk, 3, 1),
                       MakeResult(q[2], QueryStatus::kLowConfidence, 8, 3),
                       MakeResult(q[3], QueryStatus::kFailed, 1, 0.5),
                       MakeResult(q[5], QueryStatus::kOk, 20, 10),
                       MakeResult(q[0], QueryStatus::kOk, 1, 1),
                       MakeResult(q[0], QueryStatus::kOk, 1, 1)};
    results.results[5].name = "no-truth";
    results.results[6].name = "ghost";
    for (QueryResult& r : results.results) r.pose_source = PoseSource::kPnp;
    results.results[2].pose_source = PoseSource::kPhotometric;
    results.results[3].pose_source = PoseSource::kPrior;
    // q5 was refined from a retrieval view, its pose left unsolved.
    results.results[4].pose_source = PoseSource::kRetrieval;
    results.results[4].retrieved_view = "views/12.png";
    results.results[1].retrieved_view = "views/3.png";
  }
};

TEST(PoseEvalTest, ParsesRecallThresholdsAsTheirLabelsWriteThem) {
  const std::vector<RecallThreshold> t = ParseRecallThresholds("0.5cm/0.2deg,0.1m/5deg,10cm/5deg");
  ASSERT_EQ(t.size(), 3u);
  EXPECT_DOUBLE_EQ(t[0].translation_m, 0.005);
  EXPECT_DOUBLE_EQ(t[0].rotation_deg, 0.2);
  EXPECT_DOUBLE_EQ(t[1].translation_m, 0.1);
  EXPECT_DOUBLE_EQ(t[2].translation_m, 0.1);
  EXPECT_EQ(t[0].Label(), "0.5cm/0.2deg");
  for (const std::string bad : {"", "5cm", "5cm/2", "5/2deg", "-1cm/2deg", "0cm/2deg", "5cm/2degx", "5cmm/2deg",
                                "abc/def", "5cm/nandeg"}) {
    try {
      ParseRecallThresholds(bad);
      ADD_FAILURE() << "no throw for \"" << bad << "\"";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(bad), std::string::npos) << e.what();
    }
  }
}

TEST(PoseEvalTest, MediansAndRecallsWithMissingAndFailedResults) {
  const Fixture f;
  const EvalReport report = Evaluate(f.queries, f.results);
  const EvalCounts& c = report.counts;
  EXPECT_EQ(c.queries, 7u);
  EXPECT_EQ(c.with_ground_truth, 6u);
  EXPECT_EQ(c.results, 7u);
  EXPECT_EQ(c.results_missing, 1u);
  EXPECT_EQ(c.results_unmatched, 1u);
  EXPECT_EQ(report.unmatched_results, std::vector<std::string>{"ghost"});
  EXPECT_EQ(c.ok, 4u);  // q0, q1, q5, no-truth
  EXPECT_EQ(c.low_confidence, 1u);
  EXPECT_EQ(c.failed, 1u);
  EXPECT_EQ(c.with_prior, 6u);
  EXPECT_EQ(c.from_pnp, 3u);  // the unmatched "ghost" is not counted
  EXPECT_EQ(c.from_photometric, 1u);
  EXPECT_EQ(c.from_prior, 1u);
  EXPECT_EQ(c.from_retrieval, 1u);
  EXPECT_EQ(c.from_retrieved_view, 2u);
  EXPECT_EQ(c.ok_from_retrieved_view, 2u);

  // Translations 0.5, 3, 8, 1 (failed: its pose counts), inf (missing), 20 cm:
  // sorted 0.5 1 3 8 20 inf, median (3 + 8) / 2.
  EXPECT_EQ(report.refined.evaluated, 6u);
  EXPECT_NEAR(report.refined.median_translation_m, 0.055, 1e-12);
  // Rotations 0.5 1 3 0.5 inf 10: sorted 0.5 0.5 1 3 10 inf.
  EXPECT_NEAR(report.refined.median_rotation_deg, 2.0, 1e-9);
  // 10cm/5deg: q0, q1, q2 (low confidence counts); q3 failed is a miss even
  // though its pose is close; q4 missing; q5 too far.
  ASSERT_EQ(report.refined.recall.size(), 4u);
  EXPECT_DOUBLE_EQ(report.refined.recall[0], 3.0 / 6);
  EXPECT_DOUBLE_EQ(report.refined.recall[1], 2.0 / 6);
  EXPECT_DOUBLE_EQ(report.refined.recall[2], 1.0 / 6);
  EXPECT_DOUBLE_EQ(report.refined.recall[3], 1.0 / 6);

  // Priors 4 8 12 30 50 70 cm, 1..6 deg.
  EXPECT_EQ(report.prior.evaluated, 6u);
  EXPECT_NEAR(report.prior.median_translation_m, 0.21, 1e-12);
  EXPECT_NEAR(report.prior.median_rotation_deg, 3.5, 1e-9);
  EXPECT_DOUBLE_EQ(report.prior.recall[0], 2.0 / 6);  // 4 cm/1 deg, 8 cm/2 deg
  EXPECT_DOUBLE_EQ(report.prior.recall[1], 1.0 / 6);

  ASSERT_EQ(report.rows.size(), 7u);
  EXPECT_FALSE(report.rows[4].found);
  EXPECT_TRUE(std::isinf(report.rows[4].error.translation_m));
  EXPECT_EQ(report.rows[3].status, QueryStatus::kFailed);
  EXPECT_NEAR(report.rows[3].error.translation_m, 0.01, 1e-12);
  EXPECT_FALSE(report.rows[6].has_ground_truth);
  EXPECT_TRUE(report.rows[6].found);

  EXPECT_DOUBLE_EQ(report.seconds_per_result, 2.0);
  ASSERT_EQ(report.median_stage_ms.size(), 2u);
  EXPECT_EQ(report.median_stage_ms[0].stage, "render");
  EXPECT_DOUBLE_EQ(report.median_stage_ms[0].ms, 11.0);  // 10.5 11 11 11 13 18 30
  EXPECT_EQ(report.median_stage_ms[1].stage, "pnp");
}

TEST(PoseEvalTest, CountsRefinedPosesFartherThanTheirPrior) {
  const Fixture f;
  const EvalReport report = Evaluate(f.queries, f.results);
  // Priors 4/1, 8/2, 12/3, 30/4, 50/5, 70/6 (cm/deg). Poses other than the
  // prior itself: q0 0.5/0.5 (closer), q1 3/1 (closer), q2 8/3 (low
  // confidence, as far in rotation: a tie is not farther), q5 20/10 (ok,
  // farther in rotation, from a retrieved view). q3 failed returns its
  // prior: not counted.
  EXPECT_EQ(report.counts.refined_farther_than_prior, 1u);
  EXPECT_EQ(report.counts.ok_farther_than_prior, 1u);
  EXPECT_EQ(report.counts.ok_from_retrieved_view_farther_than_prior, 1u);
  EXPECT_TRUE(report.rows[5].farther_than_prior);
  EXPECT_FALSE(report.rows[0].farther_than_prior);
  EXPECT_FALSE(report.rows[3].farther_than_prior);
  // Farther in either error counts.
  EXPECT_TRUE(FartherThanPrior({0.01, 0.3}, {0.05, 0.2}));
  EXPECT_TRUE(FartherThanPrior({0.06, 0.1}, {0.05, 0.2}));
  EXPECT_FALSE(FartherThanPrior({0.05, 0.2}, {0.05, 0.2}));
}

TEST(PoseEvalTest, CovarianceFrameErrorIsTheCovariancesParameters) {
  // ugs/pnp/absolute_pose.h: R' = Exp(dw) R (dw in the camera frame), c' = c + dc.
  const Rigid3d estimate = SomePose(3);
  const Eigen::Vector3d dw(0.002, -0.001, 0.003), dc(0.01, 0.02, -0.005);
  Rigid3d truth;
  truth.rotation = Eigen::Quaterniond(Eigen::AngleAxisd(dw.norm(), dw.normalized())) * estimate.rotation;
  truth.translation = -(truth.rotation * (CameraCentreInWorld(estimate) + dc));
  const Eigen::Matrix<double, 6, 1> e = CovarianceFrameError(estimate, truth);
  EXPECT_LT((e.head<3>() - dw).norm(), 1e-12);
  EXPECT_LT((e.tail<3>() - dc).norm(), 1e-12);
  EXPECT_LT(CovarianceFrameError(truth, truth).norm(), 1e-15);
}

TEST(PoseEvalTest, ChiSquareQuantilesOfSixDegrees) {
  // Tables of the chi-square distribution, 6 degrees of freedom.
  EXPECT_NEAR(ChiSquare6Quantile(0.5), 5.3481, 1e-4);
  EXPECT_NEAR(ChiSquare6Quantile(0.9), 10.6446, 1e-4);
  EXPECT_NEAR(ChiSquare6Quantile(0.95), 12.5916, 1e-4);
  EXPECT_NEAR(ChiSquare6Quantile(0.99), 16.8119, 1e-4);
  EXPECT_THROW(ChiSquare6Quantile(0), std::invalid_argument);
  EXPECT_THROW(ChiSquare6Quantile(1), std::invalid_argument);
}

TEST(PoseEvalTest, ErrorsDrawnFromTheirCovarianceAreCalibrated) {
  // 2000 ok poses whose errors are drawn from the covariance they report:
  // each level's ellipsoid holds that share of them. Twice the errors (a
  // covariance 4x too small) put far fewer inside.
  std::mt19937_64 rng(7);
  std::normal_distribution<double> normal;
  for (double scale : {1.0, 2.0}) {
    QuerySet queries;
    ResultSet results;
    for (int i = 0; i < 2000; ++i) {
      Query query = MakeQuery("q" + std::to_string(i), i % 5, 5, 1);
      Eigen::Matrix<double, 6, 6> a = Eigen::Matrix<double, 6, 6>::Random();
      const Eigen::Matrix<double, 6, 6> covariance = 1e-6 * (a * a.transpose() + Eigen::Matrix<double, 6, 6>::Identity());
      Eigen::Matrix<double, 6, 1> z;
      for (int k = 0; k < 6; ++k) z[k] = normal(rng);
      const Eigen::Matrix<double, 6, 6> l = Eigen::LLT<Eigen::Matrix<double, 6, 6>>(covariance).matrixL();
      const Eigen::Matrix<double, 6, 1> e = scale * (l * z);
      // The estimate is the truth moved by -e (CovarianceFrameError(estimate, truth) = e).
      const Rigid3d& truth = *query.ground_truth;
      const Eigen::Vector3d dw = e.head<3>();
      QueryResult result;
      result.name = query.name;
      result.status = QueryStatus::kOk;
      result.pose_source = PoseSource::kPnp;
      result.cam_from_world.rotation =
          Eigen::Quaterniond(Eigen::AngleAxisd(dw.norm(), dw.normalized())).conjugate() * truth.rotation;
      result.cam_from_world.translation =
          -(result.cam_from_world.rotation * (CameraCentreInWorld(truth) - Eigen::Vector3d(e.tail<3>())));
      result.covariance = covariance;
      queries.queries.push_back(std::move(query));
      results.results.push_back(std::move(result));
    }
    const CovarianceCalibration c = Evaluate(queries, results).calibration;
    ASSERT_EQ(c.poses, 2000u);
    ASSERT_EQ(c.levels.size(), c.inside.size());
    for (std::size_t k = 0; k < c.levels.size(); ++k) {
      if (scale == 1.0) {
        EXPECT_NEAR(c.inside[k], c.levels[k], 0.03) << c.levels[k];
      } else {
        EXPECT_LT(c.inside[k], c.levels[k] - 0.1) << c.levels[k];
      }
    }
    if (scale == 1.0) {
      EXPECT_NEAR(c.median_mahalanobis_sq, 5.35, 0.4);
    }
  }
}

TEST(PoseEvalTest, MostlyMissingGivesInfiniteMedian) {
  Fixture f;
  f.results.results.resize(2);  // q0, q1 only: 4 of 6 missing
  const EvalReport report = Evaluate(f.queries, f.results);
  EXPECT_TRUE(std::isinf(report.refined.median_translation_m));
  const nlohmann::json json = nlohmann::json::parse(EvalReportJson(report));
  EXPECT_TRUE(json["refined"]["median_translation_m"].is_null());
  EXPECT_NE(FormatEvalTable(report).find("inf"), std::string::npos);
}

TEST(PoseEvalTest, RejectsDuplicatesAndBadThresholds) {
  Fixture f;
  EXPECT_THROW(Evaluate(f.queries, f.results, {}), std::invalid_argument);
  EXPECT_THROW(Evaluate(f.queries, f.results, {{0, 5}}), std::invalid_argument);
  ResultSet duplicated = f.results;
  duplicated.results.push_back(duplicated.results.front());
  EXPECT_THROW(Evaluate(f.queries, duplicated), std::invalid_argument);
  QuerySet queries = f.queries;
  queries.queries.push_back(queries.queries.front());
  EXPECT_THROW(Evaluate(queries, f.results), std::invalid_argument);
}

TEST(PoseEvalTest, TableAndJson) {
  const Fixture f;
  const EvalReport report = Evaluate(f.queries, f.results);
  const std::string table = FormatEvalTable(report);
  EXPECT_NE(table.find("test-config"), std::string::npos) << table;
  EXPECT_NE(table.find("5.50"), std::string::npos) << table;   // median cm
  EXPECT_NE(table.find("50.0"), std::string::npos) << table;   // recall 10cm/5deg %
  EXPECT_NE(table.find("21.00"), std::string::npos) << table;  // prior median cm
  EXPECT_NE(table.find("missing"), std::string::npos) << table;

  const nlohmann::json json = nlohmann::json::parse(EvalReportJson(report));
  EXPECT_EQ(json["format"], "ugs-eval");
  EXPECT_EQ(json["counts"]["results_missing"], 1);
  EXPECT_EQ(json["counts"]["pose_source"]["photometric"], 1);
  EXPECT_NE(table.find("1 photometric"), std::string::npos) << table;
  EXPECT_EQ(json["counts"]["pose_source"]["retrieval"], 1);
  EXPECT_EQ(json["counts"]["from_retrieved_view"], 2);
  EXPECT_NE(table.find("1 retrieval"), std::string::npos) << table;
  EXPECT_NE(table.find("2 refined from a retrieved view (2 ok)"), std::string::npos) << table;
  EXPECT_NEAR(json["refined"]["median_translation_m"].get<double>(), 0.055, 1e-12);
  EXPECT_EQ(json["refined"]["recall"][0]["label"], "10cm/5deg");
  EXPECT_DOUBLE_EQ(json["refined"]["recall"][0]["recall"].get<double>(), 0.5);
  EXPECT_EQ(json["queries"].size(), 7u);
  EXPECT_TRUE(json["queries"][4]["error"]["translation_m"].is_null());
  EXPECT_EQ(json["queries"][4]["status"], "missing");
  EXPECT_TRUE(json["queries"][6]["error"].is_null());
  EXPECT_EQ(json["unmatched_results"][0], "ghost");
}

TEST(PoseEvalTest, SideBySide) {
  const Fixture f;
  ResultSet better = f.results;
  better.config = "default";
  for (QueryResult& result : better.results) result.status = QueryStatus::kOk;
  const std::string text =
      FormatSideBySide({{"gscpr", Evaluate(f.queries, f.results)}, {"default", Evaluate(f.queries, better)}});
  EXPECT_NE(text.find("gscpr"), std::string::npos) << text;
  EXPECT_NE(text.find("default"), std::string::npos) << text;
  EXPECT_NE(text.find("prior (top-1)"), std::string::npos) << text;
  EXPECT_NE(text.find("66.7"), std::string::npos) << text;  // q3 no longer failed: 4/6
  EXPECT_THROW(FormatSideBySide({{"a", Evaluate(f.queries, f.results)},
                                 {"b", Evaluate(f.queries, f.results, {{0.1, 5}})}}),
               std::invalid_argument);
}

}  // namespace
}  // namespace ugs
