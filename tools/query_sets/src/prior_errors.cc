// Prior error distributions from real pose files (ugs/query_sets/prior_errors.h).
#include "ugs/query_sets/prior_errors.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <fstream>
#include <random>
#include <sstream>
#include <stdexcept>
#include <unordered_map>
#include <unordered_set>

#include "ugs/eval/pose_eval.h"
#include "ugs/formats/error.h"
#include "ugs/formats/queries.h"

namespace ugs {
namespace {

constexpr const char* kFieldNames[] = {"name", "qw", "qx", "qy", "qz", "tx", "ty", "tz"};

std::vector<std::string> SplitWhiteSpace(const std::string& line) {
  std::vector<std::string> fields;
  std::istringstream in(line);
  for (std::string field; in >> field;) fields.push_back(field);
  return fields;
}

bool ParseDouble(const std::string& text, double* value) {
  const char* end = text.data() + text.size();
  const auto [ptr, ec] = std::from_chars(text.data(), end, *value);
  return ec == std::errc() && ptr == end && std::isfinite(*value);
}

// SplitMix64's finaliser: a counter-based generator, so every draw is a pure
// function of its key.
uint64_t Mix(uint64_t x) {
  x += 0x9e3779b97f4a7c15ull;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
  return x ^ (x >> 31);
}

// Uniform in [0, 1) from (key, counter).
double Uniform(uint64_t key, uint64_t counter) { return double(Mix(key ^ Mix(counter)) >> 11) * 0x1.0p-53; }

// Uniform in [0, n) without the modulo bias worth mentioning (Lemire's
// multiply-shift).
std::size_t UniformIndex(uint64_t key, std::size_t n) {
  return static_cast<std::size_t>((static_cast<unsigned __int128>(Mix(key)) * n) >> 64);
}

Eigen::Vector3d UniformUnitVector(uint64_t key, uint64_t counter) {
  const double z = 2.0 * Uniform(key, counter) - 1.0;
  const double phi = 2.0 * M_PI * Uniform(key, counter + 1);
  const double r = std::sqrt(std::max(0.0, 1.0 - z * z));
  return {r * std::cos(phi), r * std::sin(phi), z};
}

// numpy.percentile's default (linear interpolation between order statistics).
double Percentile(const std::vector<double>& sorted, double fraction) {
  if (sorted.empty()) return 0;
  const double position = fraction * double(sorted.size() - 1);
  const std::size_t lower = static_cast<std::size_t>(std::floor(position));
  const std::size_t upper = std::min(lower + 1, sorted.size() - 1);
  return sorted[lower] + (position - double(lower)) * (sorted[upper] - sorted[lower]);
}

}  // namespace

std::vector<PoseLine> ReadPoseLines(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw FormatError(path, "file", "cannot be opened for reading");
  std::vector<PoseLine> lines;
  std::unordered_set<std::string> keys;
  std::string text;
  for (int number = 1; std::getline(in, text); ++number) {
    const std::vector<std::string> fields = SplitWhiteSpace(text);
    if (fields.empty() || fields[0][0] == '#') continue;
    const std::string where = "line " + std::to_string(number);
    if (fields.size() < 8) {
      throw FormatError(path, where, "expected \"name qw qx qy qz tx ty tz [numbers...]\", got " +
                                         std::to_string(fields.size()) + " fields");
    }
    double values[7];
    for (int i = 0; i < 7; ++i) {
      if (!ParseDouble(fields[i + 1], &values[i])) {
        throw FormatError(path, where + " " + kFieldNames[i + 1], "not a finite number: \"" + fields[i + 1] + "\"");
      }
    }
    PoseLine pose;
    pose.name = fields[0];
    pose.line = number;
    try {
      pose.cam_from_world = CamFromWorldFromUnitQuaternion(Eigen::Vector4d(values[0], values[1], values[2], values[3]),
                                                           Eigen::Vector3d(values[4], values[5], values[6]));
    } catch (const std::invalid_argument& e) {
      throw FormatError(path, where + " qvec", "image \"" + pose.name + "\": " + e.what());
    }
    for (std::size_t i = 8; i < fields.size(); ++i) {
      double value;
      if (!ParseDouble(fields[i], &value)) {
        throw FormatError(path, where + " field " + std::to_string(i + 1), "not a finite number: \"" + fields[i] + "\"");
      }
      pose.extra.push_back(value);
    }
    if (!keys.insert(NormalizeImageName(pose.name)).second) {
      throw FormatError(path, where, "duplicate image \"" + pose.name + "\"");
    }
    lines.push_back(std::move(pose));
  }
  return lines;
}

std::string NormalizeImageName(const std::string& name) {
  std::string key = name;
  while (key.rfind("./", 0) == 0) key.erase(0, 2);
  if (key.rfind("data/", 0) == 0) key.erase(0, 5);
  std::replace(key.begin(), key.end(), '/', '-');
  std::replace(key.begin(), key.end(), '_', '-');
  return key;
}

PriorError MakePriorError(const std::string& name, const Rigid3d& prior_cam_from_world,
                          const Rigid3d& truth_cam_from_world) {
  PriorError error;
  error.name = name;
  error.prior_from_truth = prior_cam_from_world * truth_cam_from_world.Inverse();
  const PoseError magnitude = ComputePoseError(prior_cam_from_world, truth_cam_from_world);
  error.rotation_deg = magnitude.rotation_deg;
  error.translation_m = magnitude.translation_m;
  return error;
}

PriorJoin JoinPriorsWithTruth(const std::vector<PoseLine>& priors, const std::vector<PoseLine>& truths) {
  PriorJoin join;
  join.priors = priors.size();
  join.truths = truths.size();
  std::unordered_map<std::string, const PoseLine*> by_key;
  for (const PoseLine& truth : truths) by_key.emplace(NormalizeImageName(truth.name), &truth);
  for (const PoseLine& prior : priors) {
    const std::string key = NormalizeImageName(prior.name);
    const auto it = by_key.find(key);
    if (it == by_key.end()) {
      join.unmatched_priors.push_back(prior.name);
      continue;
    }
    join.errors.push_back(MakePriorError(key, prior.cam_from_world, it->second->cam_from_world));
  }
  return join;
}

std::vector<PriorError> PriorErrorsFromColumns(const std::vector<PoseLine>& priors) {
  std::vector<PriorError> errors;
  for (const PoseLine& prior : priors) {
    if (prior.extra.size() < 2 || prior.extra[0] < 0 || prior.extra[1] < 0) {
      throw std::invalid_argument("PriorErrorsFromColumns: line " + std::to_string(prior.line) + " (\"" + prior.name +
                                  "\") has no non-negative rot_err_deg trans_err_m columns");
    }
    PriorError error;
    error.name = NormalizeImageName(prior.name);
    error.rotation_deg = prior.extra[0];
    error.translation_m = prior.extra[1];
    error.has_direction = false;
    errors.push_back(std::move(error));
  }
  return errors;
}

ErrorColumnCheck CheckErrorColumns(const std::vector<PoseLine>& priors, const std::vector<PoseLine>& truths) {
  const std::vector<PriorError> columns = PriorErrorsFromColumns(priors);
  std::unordered_map<std::string, const PriorError*> column_by_key;
  for (const PriorError& error : columns) column_by_key.emplace(error.name, &error);
  std::vector<double> dt, dr;
  for (const PriorError& computed : JoinPriorsWithTruth(priors, truths).errors) {
    const PriorError& column = *column_by_key.at(computed.name);
    dt.push_back(std::abs(computed.translation_m - column.translation_m));
    dr.push_back(std::abs(computed.rotation_deg - column.rotation_deg));
  }
  ErrorColumnCheck check;
  check.compared = dt.size();
  if (dt.empty()) return check;
  std::sort(dt.begin(), dt.end());
  std::sort(dr.begin(), dr.end());
  check.max_translation_diff_m = dt.back();
  check.max_rotation_diff_deg = dr.back();
  check.median_translation_diff_m = Percentile(dt, 0.5);
  check.median_rotation_diff_deg = Percentile(dr, 0.5);
  return check;
}

ErrorStats ComputeErrorStats(const std::vector<PriorError>& errors) {
  ErrorStats stats;
  stats.count = errors.size();
  if (errors.empty()) return stats;
  std::vector<double> t, r;
  for (const PriorError& e : errors) {
    t.push_back(e.translation_m);
    r.push_back(e.rotation_deg);
  }
  std::sort(t.begin(), t.end());
  std::sort(r.begin(), r.end());
  stats.median_translation_m = Percentile(t, 0.5);
  stats.p90_translation_m = Percentile(t, 0.9);
  stats.max_translation_m = t.back();
  stats.median_rotation_deg = Percentile(r, 0.5);
  stats.p90_rotation_deg = Percentile(r, 0.9);
  stats.max_rotation_deg = r.back();
  return stats;
}

const char* ErrorReferenceName(ErrorReference reference) {
  switch (reference) {
    case ErrorReference::kPseudoGroundTruth:
      return "pgt";
    case ErrorReference::kReferenceEstimator:
      return "reference-estimator";
    case ErrorReference::kErrorColumns:
      return "error-columns";
  }
  return "pgt";
}

std::string PriorErrorDistribution::Label() const {
  return estimator + "/" + dataset + (scene.empty() ? "" : "/" + scene);
}

std::string DrawOptions::Validate() const {
  if (!std::isfinite(translation_scale) || translation_scale < 0) {
    std::ostringstream text;
    text << "translation_scale must be finite and >= 0, got " << translation_scale;
    return text.str();
  }
  return "";
}

Rigid3d ApplyPriorError(const PriorError& error, const Rigid3d& truth_cam_from_world, double translation_scale,
                        uint64_t random_key) {
  if (error.has_direction) {
    const Rigid3d scaled(error.prior_from_truth.rotation, translation_scale * error.prior_from_truth.translation);
    return scaled * truth_cam_from_world;
  }
  // Magnitudes only: dR about a uniform axis, the centre offset along a
  // uniform direction, both in the true camera's frame (isotropic: an
  // assumption the full errors do not need).
  const Eigen::Vector3d axis = UniformUnitVector(random_key, 0);
  const Eigen::Vector3d direction = UniformUnitVector(random_key, 2);
  const Eigen::Quaterniond delta(Eigen::AngleAxisd(error.rotation_deg * M_PI / 180.0, axis));
  const Eigen::Quaterniond rotation = delta * truth_cam_from_world.rotation;
  const Eigen::Vector3d offset_in_cam = translation_scale * error.translation_m * direction;
  const Eigen::Vector3d centre =
      CameraCentreInWorld(truth_cam_from_world) + truth_cam_from_world.rotation.conjugate() * offset_in_cam;
  return Rigid3d(rotation, -(rotation * centre));
}

DrawnPrior DrawPrior(const PriorErrorDistribution& distribution, const Rigid3d& truth_cam_from_world,
                     uint64_t query_index, uint64_t draw_index, const DrawOptions& options) {
  if (distribution.errors.empty()) {
    throw std::invalid_argument("DrawPrior: the distribution " + distribution.Label() + " holds no errors");
  }
  if (const std::string problem = options.Validate(); !problem.empty()) {
    throw std::invalid_argument("DrawPrior: " + problem);
  }
  const uint64_t key = Mix(Mix(Mix(options.seed) + query_index) + draw_index);
  DrawnPrior drawn;
  drawn.error_index = UniformIndex(key ^ 0x1ull, distribution.errors.size());
  drawn.cam_from_world = ApplyPriorError(distribution.errors[drawn.error_index], truth_cam_from_world,
                                         options.translation_scale, Mix(key ^ 0x2ull));
  return drawn;
}

PriorErrorDistribution SyntheticPriorErrors(double median_translation_m, double median_rotation_deg,
                                            std::size_t count, uint64_t seed) {
  if (!(median_translation_m > 0) || !(median_rotation_deg > 0) || count == 0)
    throw std::invalid_argument("SyntheticPriorErrors: medians must be positive and count non-zero");
  PriorErrorDistribution d;
  d.estimator = "synthetic";
  d.dataset = "lognormal";
  d.reference = ErrorReference::kErrorColumns;
  d.reference_note = "log-normal magnitudes, median " + std::to_string(median_translation_m) + " m / " +
                     std::to_string(median_rotation_deg) + " deg, log-sigma 0.8; random directions";
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> normal(0.0, 0.8);
  for (std::size_t i = 0; i < count; ++i) {
    PriorError e;
    e.name = "synthetic-" + std::to_string(i);
    e.translation_m = median_translation_m * std::exp(normal(rng));
    e.rotation_deg = std::min(180.0, median_rotation_deg * std::exp(normal(rng)));
    e.has_direction = false;
    d.errors.push_back(e);
  }
  return d;
}

PriorErrorDistribution ExactPriorErrors() {
  PriorErrorDistribution d;
  d.estimator = "exact";
  d.dataset = "truth";
  d.reference_note = "no error: the priors are the ground-truth poses";
  PriorError e;
  e.name = "exact";
  d.errors.push_back(e);  // identity prior_from_truth, zero magnitudes
  return d;
}

}  // namespace ugs
