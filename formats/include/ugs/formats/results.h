// R.json: what a localizer returned for each query of a Q.json, with timings
// and the run's settings; and the visual-localization benchmark's text layout.
// Layout and rules: docs/queries.md.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "ugs/formats/pose.h"

namespace ugs {

// kOk: a pose the localizer trusts. kLowConfidence: a pose it returns but
// flags (few inliers, a weak score). kFailed: no refined pose; the pose field
// holds whatever the localizer fell back to (normally the prior).
enum class QueryStatus { kOk, kLowConfidence, kFailed };

// "ok", "low_confidence", "failed".
const char* QueryStatusName(QueryStatus status);
// The inverse; std::invalid_argument naming the text and the valid names.
QueryStatus ParseQueryStatus(const std::string& text);

// Where a result's pose came from: the prior itself (nothing refined it), a
// PnP solution (the evidence behind num_inliers and the covariance), or the
// photometric alignment (no PnP evidence for it).
// What a result's pose is: the prior unchanged, a PnP's, the photometric
// alignment's, or a retrieved view's pose unchanged (a query without a
// prior whose refinement found nothing better).
enum class PoseSource { kPrior, kPnp, kPhotometric, kRetrieval };

// "prior", "pnp", "photometric", "retrieval".
const char* PoseSourceName(PoseSource source);
// The inverse; std::invalid_argument naming the text and the valid names.
PoseSource ParsePoseSource(const std::string& text);

struct StageTime {
  std::string stage;  // e.g. "render", "match", "pnp"
  double ms = 0;
};

struct QueryResult {
  std::string name;  // the query's name in Q.json
  QueryStatus status = QueryStatus::kFailed;
  std::string reason;  // why it failed or is low-confidence; may be empty
  Rigid3d cam_from_world;
  // Optional in R.json ("pose_source"; files from before it existed read as
  // prior when failed, else pnp).
  PoseSource pose_source = PoseSource::kPrior;
  int num_inliers = 0;
  // 6x6 pose covariance, order (rotation in rad in the camera frame, camera
  // centre in m in the world), when the localizer estimates one.
  std::optional<Eigen::Matrix<double, 6, 6>> covariance;
  std::vector<StageTime> stage_times;  // in pipeline order; stage names unique
  int prior_index = -1;                // the prior that led to the pose, -1 if none
  double score = 0;
  // The map's retrieval view whose pose led to the pose (a query without a
  // prior, or priors that found no evidence); empty when the query's prior
  // did. Optional in R.json ("retrieved_view").
  std::string retrieved_view;
  // How well the map renders the photo at the pose: the ZNCC of their greys
  // in [-1, 1] (ugs/localizer.h, LocalizeResult::render_zncc). Optional in
  // R.json ("render_zncc"); absent where the localizer measured none.
  std::optional<double> render_zncc;
};

struct ResultSet {
  std::string config;  // configuration name, e.g. "gscpr" or "default"
  std::string map;     // the map file used
  uint64_t seed = 0;
  int threads = 0;
  double total_seconds = 0;
  std::vector<QueryResult> results;
};

// std::invalid_argument on an empty or duplicate name, a duplicate stage, or
// a non-finite pose, covariance, score, time or total (JSON has no NaN).
void WriteResults(const std::string& path, const ResultSet& set);
// FormatError naming the file, the JSON path and the query on a missing
// field, wrong type, unknown status, bad quaternion, duplicate name or stage,
// or a format/version other than "ugs-results"/1.
ResultSet ReadResults(const std::string& path);

// The visual-localization benchmark's submission layout: one line
// "name qw qx qy qz tx ty tz" per result (cam_from_world, w >= 0), every
// status included (a failed query's fallback pose scores like a missing one
// at worst). std::invalid_argument on a name with white space or a
// non-finite pose.
void WriteBenchmarkTxt(const std::string& path, const ResultSet& set);

}  // namespace ugs
