// Pose errors and the evaluation of a ResultSet (ugs/eval/pose_eval.h).
#include "ugs/eval/pose_eval.h"

#include <algorithm>
#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <unordered_map>

#include "ugs/eval/numpy_median.h"

namespace ugs {
namespace {

constexpr double kInfinity = std::numeric_limits<double>::infinity();


// errors[i] with usable[i]: a pose that may count for recall.
EvalStats Statistics(const std::vector<PoseError>& errors, const std::vector<bool>& usable,
                     const std::vector<RecallThreshold>& thresholds) {
  EvalStats stats;
  stats.evaluated = errors.size();
  std::vector<double> translations, rotations;
  for (const PoseError& e : errors) {
    translations.push_back(e.translation_m);
    rotations.push_back(e.rotation_deg);
  }
  stats.median_translation_m = NumpyMedian(translations);
  stats.median_rotation_deg = NumpyMedian(rotations);
  for (const RecallThreshold& threshold : thresholds) {
    std::size_t hits = 0;
    for (std::size_t i = 0; i < errors.size(); ++i) hits += usable[i] && WithinThreshold(errors[i], threshold);
    stats.recall.push_back(errors.empty() ? 0.0 : double(hits) / double(errors.size()));
  }
  return stats;
}

void CheckThresholds(const std::vector<RecallThreshold>& thresholds) {
  if (thresholds.empty()) throw std::invalid_argument("Evaluate: no recall thresholds");
  for (const RecallThreshold& t : thresholds) {
    if (!(t.translation_m > 0) || !(t.rotation_deg > 0) || !std::isfinite(t.translation_m) ||
        !std::isfinite(t.rotation_deg)) {
      throw std::invalid_argument("Evaluate: recall threshold " + t.Label() + " must be positive and finite");
    }
  }
}

// Medians per stage over the results that report it, stages in first-seen order.
std::vector<StageTime> MedianStageTimes(const ResultSet& results) {
  std::vector<std::string> order;
  std::unordered_map<std::string, std::vector<double>> times;
  for (const QueryResult& result : results.results) {
    for (const StageTime& stage : result.stage_times) {
      auto [it, inserted] = times.try_emplace(stage.stage);
      if (inserted) order.push_back(stage.stage);
      it->second.push_back(stage.ms);
    }
  }
  std::vector<StageTime> medians;
  for (const std::string& stage : order) medians.push_back({stage, NumpyMedian(times[stage])});
  return medians;
}

// Calibration levels of CovarianceCalibration.
constexpr double kCalibrationLevels[] = {0.5, 0.68, 0.8, 0.9, 0.95, 0.99};

// P(X <= x) for X ~ chi-square with 6 degrees of freedom (closed form for an
// even count: 1 - e^(-x/2) (1 + x/2 + (x/2)^2 / 2)).
double ChiSquare6Cdf(double x) {
  const double h = 0.5 * x;
  return 1.0 - std::exp(-h) * (1.0 + h + 0.5 * h * h);
}

// The prior a result descends from (its prior_index when valid, else the
// first): the pose the localizer was handed.
const PosePrior& OwnPrior(const Query& query, const QueryResult& result) {
  const int i = result.prior_index;
  return i >= 0 && std::size_t(i) < query.priors.size() ? query.priors[i] : query.priors.front();
}

CovarianceCalibration Calibration(const std::vector<EvalRow>& rows) {
  CovarianceCalibration c;
  std::vector<double> values;
  for (const EvalRow& row : rows)
    if (row.found && row.status == QueryStatus::kOk && row.mahalanobis_sq >= 0) values.push_back(row.mahalanobis_sq);
  c.poses = values.size();
  for (double level : kCalibrationLevels) {
    const double radius = ChiSquare6Quantile(level);
    c.levels.push_back(level);
    c.inside.push_back(values.empty() ? 0.0
                                      : double(std::count_if(values.begin(), values.end(),
                                                             [&](double m) { return m <= radius; })) /
                                            double(values.size()));
  }
  c.median_mahalanobis_sq = values.empty() ? 0.0 : NumpyMedian(values);
  return c;
}

}  // namespace

bool FartherThanPrior(const PoseError& pose, const PoseError& prior) {
  // Rounding is no difference: a tie computed two ways may differ by 1e-15.
  constexpr double kTie = 1e-9;
  return pose.translation_m > prior.translation_m + kTie || pose.rotation_deg > prior.rotation_deg + kTie;
}

Eigen::Matrix<double, 6, 1> CovarianceFrameError(const Rigid3d& estimate_cam_from_world,
                                                 const Rigid3d& truth_cam_from_world) {
  const Eigen::Quaterniond delta =
      truth_cam_from_world.rotation.normalized() * estimate_cam_from_world.rotation.normalized().conjugate();
  const Eigen::AngleAxisd axis_angle(delta);
  Eigen::Matrix<double, 6, 1> e;
  double angle = axis_angle.angle();
  if (angle > M_PI) angle -= 2 * M_PI;  // the shorter way round
  e.head<3>() = angle * axis_angle.axis();
  e.tail<3>() = CameraCentreInWorld(truth_cam_from_world) - CameraCentreInWorld(estimate_cam_from_world);
  return e;
}

double ChiSquare6Quantile(double level) {
  if (!(level > 0 && level < 1)) throw std::invalid_argument("ChiSquare6Quantile: level must be in (0, 1)");
  double lo = 0, hi = 1;
  while (ChiSquare6Cdf(hi) < level) hi *= 2;
  for (int i = 0; i < 200 && hi - lo > 1e-12 * hi; ++i) {
    const double mid = 0.5 * (lo + hi);
    (ChiSquare6Cdf(mid) < level ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

PoseError ComputePoseError(const Rigid3d& estimate_cam_from_world, const Rigid3d& truth_cam_from_world) {
  PoseError error;
  error.translation_m =
      (CameraCentreInWorld(estimate_cam_from_world) - CameraCentreInWorld(truth_cam_from_world)).norm();
  const Eigen::Quaterniond delta =
      estimate_cam_from_world.rotation.normalized() * truth_cam_from_world.rotation.normalized().conjugate();
  error.rotation_deg = 2.0 * std::atan2(delta.vec().norm(), std::abs(delta.w())) * 180.0 / M_PI;
  return error;
}

std::string RecallThreshold::Label() const {
  std::ostringstream text;
  text << translation_m * 100 << "cm/" << rotation_deg << "deg";
  return text.str();
}

std::vector<RecallThreshold> DefaultRecallThresholds() {
  return {{0.10, 5.0}, {0.05, 5.0}, {0.02, 2.0}, {0.01, 1.0}};
}

std::vector<RecallThreshold> ParseRecallThresholds(const std::string& text) {
  std::vector<RecallThreshold> out;
  std::stringstream list(text);
  std::string item;
  while (std::getline(list, item, ',')) {
    const auto fail = [&] {
      throw std::invalid_argument("recall threshold \"" + item +
                                  "\": expected DISTANCE{cm|m}/ANGLEdeg with positive numbers, e.g. 0.5cm/0.2deg");
    };
    const std::size_t slash = item.find('/');
    if (slash == std::string::npos) fail();
    const std::string distance = item.substr(0, slash), angle = item.substr(slash + 1);
    const auto number = [&](const std::string& part, const std::string& unit) {
      if (part.size() <= unit.size() || part.compare(part.size() - unit.size(), unit.size(), unit) != 0) return -1.0;
      const std::string digits = part.substr(0, part.size() - unit.size());
      std::size_t used = 0;
      double value = -1;
      try {
        value = std::stod(digits, &used);
      } catch (const std::exception&) {
        return -1.0;
      }
      return used == digits.size() && std::isfinite(value) && value > 0 ? value : -1.0;
    };
    RecallThreshold threshold;
    const double cm = number(distance, "cm"), m = cm > 0 ? -1.0 : number(distance, "m");
    threshold.translation_m = cm > 0 ? cm / 100 : m;
    threshold.rotation_deg = number(angle, "deg");
    if (!(threshold.translation_m > 0) || !(threshold.rotation_deg > 0)) fail();
    out.push_back(threshold);
  }
  if (out.empty()) throw std::invalid_argument("recall thresholds: none given in \"" + text + "\"");
  return out;
}

bool WithinThreshold(const PoseError& error, const RecallThreshold& threshold) {
  return error.translation_m < threshold.translation_m && error.rotation_deg < threshold.rotation_deg;
}

EvalReport Evaluate(const QuerySet& queries, const ResultSet& results, const std::vector<RecallThreshold>& thresholds) {
  CheckThresholds(thresholds);
  EvalReport report;
  report.config = results.config;
  report.map = results.map;
  report.thresholds = thresholds;
  report.total_seconds = results.total_seconds;
  report.seconds_per_result = results.results.empty() ? 0.0 : results.total_seconds / results.results.size();
  report.median_stage_ms = MedianStageTimes(results);

  std::unordered_map<std::string, const QueryResult*> by_name;
  for (const QueryResult& result : results.results) {
    if (!by_name.emplace(result.name, &result).second) {
      throw std::invalid_argument("Evaluate: duplicate result name \"" + result.name + "\"");
    }
  }
  std::unordered_map<std::string, bool> query_names;
  EvalCounts& counts = report.counts;
  counts.queries = queries.queries.size();
  counts.results = results.results.size();
  std::vector<PoseError> refined_errors, prior_errors;
  std::vector<bool> refined_usable;
  for (const Query& query : queries.queries) {
    if (!query_names.emplace(query.name, true).second) {
      throw std::invalid_argument("Evaluate: duplicate query name \"" + query.name + "\"");
    }
    EvalRow row;
    row.name = query.name;
    row.has_ground_truth = query.ground_truth.has_value();
    const auto found = by_name.find(query.name);
    row.found = found != by_name.end();
    row.error = {kInfinity, kInfinity};
    if (row.found) {
      const QueryResult& result = *found->second;
      row.status = result.status;
      row.num_inliers = result.num_inliers;
      counts.ok += result.status == QueryStatus::kOk;
      counts.low_confidence += result.status == QueryStatus::kLowConfidence;
      counts.failed += result.status == QueryStatus::kFailed;
      counts.from_pnp += result.pose_source == PoseSource::kPnp;
      counts.from_photometric += result.pose_source == PoseSource::kPhotometric;
      counts.from_prior += result.pose_source == PoseSource::kPrior;
      counts.from_retrieval += result.pose_source == PoseSource::kRetrieval;
      if (!result.retrieved_view.empty()) {
        ++counts.from_retrieved_view;
        counts.ok_from_retrieved_view += result.status == QueryStatus::kOk;
      }
      if (row.has_ground_truth) {
        row.error = ComputePoseError(result.cam_from_world, *query.ground_truth);
        if (result.covariance) {
          const Eigen::Matrix<double, 6, 1> e = CovarianceFrameError(result.cam_from_world, *query.ground_truth);
          const Eigen::LDLT<Eigen::Matrix<double, 6, 6>> ldlt(*result.covariance);
          if (ldlt.info() == Eigen::Success && ldlt.isPositive()) row.mahalanobis_sq = e.dot(ldlt.solve(e));
        }
        if (!query.priors.empty() && result.pose_source != PoseSource::kPrior) {
          row.own_prior_error = ComputePoseError(OwnPrior(query, result).cam_from_world, *query.ground_truth);
          row.farther_than_prior = FartherThanPrior(row.error, row.own_prior_error);
          counts.refined_farther_than_prior += row.farther_than_prior;
          counts.ok_farther_than_prior += row.farther_than_prior && result.status == QueryStatus::kOk;
          counts.ok_from_retrieved_view_farther_than_prior +=
              row.farther_than_prior && result.status == QueryStatus::kOk && !result.retrieved_view.empty();
        }
      }
    } else {
      ++counts.results_missing;
    }
    if (row.has_ground_truth) {
      ++counts.with_ground_truth;
      refined_errors.push_back(row.error);
      refined_usable.push_back(row.found && row.status != QueryStatus::kFailed);
      if (!query.priors.empty()) {
        row.has_prior = true;
        row.prior_error = ComputePoseError(query.priors.front().cam_from_world, *query.ground_truth);
        prior_errors.push_back(row.prior_error);
      }
    }
    report.rows.push_back(std::move(row));
  }
  for (const QueryResult& result : results.results) {
    if (!query_names.count(result.name)) report.unmatched_results.push_back(result.name);
  }
  counts.results_unmatched = report.unmatched_results.size();
  counts.with_prior = prior_errors.size();
  report.refined = Statistics(refined_errors, refined_usable, thresholds);
  report.prior = Statistics(prior_errors, std::vector<bool>(prior_errors.size(), true), thresholds);
  report.calibration = Calibration(report.rows);
  return report;
}

}  // namespace ugs
