// R.json reader and writer, and the benchmark text layout (docs/queries.md).
#include "ugs/formats/results.h"

#include <cmath>
#include <fstream>
#include <iomanip>
#include <limits>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <unordered_set>

#include "json_util.h"
#include "ugs/formats/error.h"
#include "ugs/formats/queries.h"

namespace ugs {
namespace {

using json_util::Field;
using OrderedJson = nlohmann::ordered_json;

constexpr const char* kFormat = "ugs-results";
constexpr int kVersion = 1;

std::string Quoted(const std::string& text) { return "\"" + text + "\""; }

[[noreturn]] void InvalidResult(const std::string& name, const std::string& message) {
  throw std::invalid_argument("WriteResults: result " + Quoted(name) + ": " + message);
}

// Parsed keeping the order of object keys: stage_ms lists the stages in
// pipeline order, which a sorted object would lose.
OrderedJson ReadOrderedFile(const std::string& path) { return json_util::ParseFile<OrderedJson>(path); }

void WriteOrderedFile(const std::string& path, const OrderedJson& document) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) throw FormatError(path, "file", "cannot be opened for writing");
  out << document.dump(2) << '\n';
  out.close();
  if (!out) throw FormatError(path, "file", "write failed");
}

// seed is a uint64: a double would round seeds above 2^53.
uint64_t ReadSeed(const OrderedJson& root, const std::string& path) {
  const auto it = root.find("seed");
  if (it == root.end()) throw FormatError(path, "seed", "missing key \"seed\"");
  if (!it->is_number_unsigned() && !(it->is_number_integer() && it->get<int64_t>() >= 0)) {
    throw FormatError(path, "seed", "expected a non-negative integer (value: " + it->dump() + ")");
  }
  return it->get<uint64_t>();
}

std::vector<StageTime> ReadStages(const Field& field, const OrderedJson& ordered, const std::string& name) {
  if (!ordered.is_object()) field.Fail("expected an object {stage: ms}");
  std::vector<StageTime> stages;
  for (const auto& item : ordered.items()) {
    const double ms = field[item.key()].Number();
    if (ms < 0) field[item.key()].Fail("result " + Quoted(name) + ": negative stage time");
    stages.push_back({item.key(), ms});
  }
  return stages;
}

QueryResult ReadResult(const Field& field, const OrderedJson& ordered) {
  QueryResult result;
  const Field name = field["name"];
  result.name = name.String();
  if (result.name.empty()) name.Fail("result names must not be empty");
  const Field status = field["status"];
  try {
    result.status = ParseQueryStatus(status.String());
  } catch (const std::invalid_argument& e) {
    status.Fail("result " + Quoted(result.name) + ": " + e.what());
  }
  result.reason = field["reason"].String();
  result.cam_from_world = json_util::ReadUnitPose(field["cam_from_world"], "result " + Quoted(result.name));
  if (const std::optional<Field> source = field.Optional("pose_source")) {
    try {
      result.pose_source = ParsePoseSource(source->String());
    } catch (const std::invalid_argument& e) {
      source->Fail("result " + Quoted(result.name) + ": " + e.what());
    }
  } else {
    result.pose_source = result.status == QueryStatus::kFailed ? PoseSource::kPrior : PoseSource::kPnp;
  }
  result.num_inliers = field["num_inliers"].Int();
  if (result.num_inliers < 0) field["num_inliers"].Fail("result " + Quoted(result.name) + ": negative count");
  const Field covariance = field["covariance"];
  if (!ordered.at("covariance").is_null()) {
    const Eigen::VectorXd values = covariance.Vector(36);
    Eigen::Matrix<double, 6, 6> matrix;
    for (int r = 0; r < 6; ++r)
      for (int c = 0; c < 6; ++c) matrix(r, c) = values[6 * r + c];
    result.covariance = matrix;
  }
  result.stage_times = ReadStages(field["stage_ms"], ordered.at("stage_ms"), result.name);
  result.prior_index = field["prior_index"].Int();
  if (result.prior_index < -1) field["prior_index"].Fail("result " + Quoted(result.name) + ": expected -1 or an index");
  result.score = field["score"].Number();
  if (const std::optional<Field> view = field.Optional("retrieved_view")) {
    result.retrieved_view = view->String();
    if (result.retrieved_view.empty()) view->Fail("result " + Quoted(result.name) + ": an empty view name");
  }
  if (const std::optional<Field> zncc = field.Optional("render_zncc")) {
    result.render_zncc = zncc->Number();
    if (!(*result.render_zncc >= -1 && *result.render_zncc <= 1))
      zncc->Fail("result " + Quoted(result.name) + ": expected a correlation in [-1, 1]");
  }
  return result;
}

OrderedJson ResultJson(const QueryResult& result) {
  Eigen::Vector4d q;
  Eigen::Vector3d t;
  ToColmap(result.cam_from_world, &q, &t);
  if (!q.allFinite() || !t.allFinite()) InvalidResult(result.name, "non-finite pose");
  if (!std::isfinite(result.score)) InvalidResult(result.name, "non-finite score");
  if (result.num_inliers < 0) InvalidResult(result.name, "negative num_inliers");
  if (result.prior_index < -1) InvalidResult(result.name, "prior_index below -1");
  OrderedJson covariance = nullptr;
  if (result.covariance) {
    if (!result.covariance->allFinite()) InvalidResult(result.name, "non-finite covariance");
    covariance = OrderedJson::array();
    for (int r = 0; r < 6; ++r)
      for (int c = 0; c < 6; ++c) covariance.push_back((*result.covariance)(r, c));
  }
  OrderedJson stages = OrderedJson::object();
  for (const StageTime& stage : result.stage_times) {
    if (!std::isfinite(stage.ms) || stage.ms < 0) InvalidResult(result.name, "stage " + Quoted(stage.stage) + ": bad time");
    if (stages.contains(stage.stage)) InvalidResult(result.name, "duplicate stage " + Quoted(stage.stage));
    stages[stage.stage] = stage.ms;
  }
  OrderedJson out = {{"name", result.name},
          {"status", QueryStatusName(result.status)},
          {"reason", result.reason},
          {"cam_from_world", {{"qvec", {q[0], q[1], q[2], q[3]}}, {"tvec", {t[0], t[1], t[2]}}}},
          {"pose_source", PoseSourceName(result.pose_source)},
          {"num_inliers", result.num_inliers},
          {"covariance", std::move(covariance)},
          {"stage_ms", std::move(stages)},
          {"prior_index", result.prior_index},
          {"score", result.score}};
  if (!result.retrieved_view.empty()) out["retrieved_view"] = result.retrieved_view;
  if (result.render_zncc) {
    if (!(*result.render_zncc >= -1 && *result.render_zncc <= 1))
      InvalidResult(result.name, "render_zncc outside [-1, 1]");
    out["render_zncc"] = *result.render_zncc;
  }
  return out;
}

}  // namespace

const char* PoseSourceName(PoseSource source) {
  switch (source) {
    case PoseSource::kPrior:
      return "prior";
    case PoseSource::kPnp:
      return "pnp";
    case PoseSource::kPhotometric:
      return "photometric";
    case PoseSource::kRetrieval:
      return "retrieval";
  }
  return "prior";
}

PoseSource ParsePoseSource(const std::string& text) {
  for (const PoseSource source : {PoseSource::kPrior, PoseSource::kPnp, PoseSource::kPhotometric, PoseSource::kRetrieval})
    if (text == PoseSourceName(source)) return source;
  throw std::invalid_argument("unknown pose source \"" + text + "\" (prior, pnp, photometric, retrieval)");
}

const char* QueryStatusName(QueryStatus status) {
  switch (status) {
    case QueryStatus::kOk:
      return "ok";
    case QueryStatus::kLowConfidence:
      return "low_confidence";
    case QueryStatus::kFailed:
      return "failed";
  }
  return "failed";
}

QueryStatus ParseQueryStatus(const std::string& text) {
  for (const QueryStatus status : {QueryStatus::kOk, QueryStatus::kLowConfidence, QueryStatus::kFailed}) {
    if (text == QueryStatusName(status)) return status;
  }
  throw std::invalid_argument("unknown status " + Quoted(text) + " (expected ok, low_confidence or failed)");
}

void WriteResults(const std::string& path, const ResultSet& set) {
  if (!std::isfinite(set.total_seconds) || set.total_seconds < 0) {
    throw std::invalid_argument("WriteResults: total_seconds must be finite and >= 0");
  }
  OrderedJson results = OrderedJson::array();
  std::unordered_set<std::string> names;
  for (const QueryResult& result : set.results) {
    if (result.name.empty()) throw std::invalid_argument("WriteResults: empty result name");
    if (!names.insert(result.name).second) InvalidResult(result.name, "duplicate name");
    results.push_back(ResultJson(result));
  }
  const OrderedJson document = {{"format", kFormat},   {"version", kVersion},
                                {"config", set.config}, {"map", set.map},
                                {"seed", set.seed},     {"threads", set.threads},
                                {"total_seconds", set.total_seconds}, {"results", std::move(results)}};
  WriteOrderedFile(path, document);
}

ResultSet ReadResults(const std::string& path) {
  const OrderedJson ordered = ReadOrderedFile(path);
  const nlohmann::json document = ordered;  // Field reads the sorted kind
  const Field root(document, path);
  const Field format = root["format"];
  if (format.String() != kFormat) format.Fail(std::string("expected \"") + kFormat + "\"");
  const Field version = root["version"];
  if (version.Int() != kVersion) version.Fail("unsupported version (this reader knows 1)");
  ResultSet set;
  set.config = root["config"].String();
  set.map = root["map"].String();
  set.seed = ReadSeed(ordered, path);
  set.threads = root["threads"].Int();
  set.total_seconds = root["total_seconds"].Number();
  if (set.total_seconds < 0) root["total_seconds"].Fail("negative time");
  const Field results = root["results"];
  std::unordered_set<std::string> names;
  for (std::size_t i = 0; i < results.ArraySize(); ++i) {
    const Field entry = results[i];
    // Checked through Field first, so a missing key reads as a FormatError.
    entry["covariance"];
    entry["stage_ms"];
    QueryResult result = ReadResult(entry, ordered.at("results").at(i));
    if (!names.insert(result.name).second) entry["name"].Fail("duplicate result name " + Quoted(result.name));
    set.results.push_back(std::move(result));
  }
  return set;
}

void WriteBenchmarkTxt(const std::string& path, const ResultSet& set) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) throw FormatError(path, "file", "cannot be opened for writing");
  out << std::setprecision(std::numeric_limits<double>::max_digits10);
  for (const QueryResult& result : set.results) {
    if (result.name.empty() || result.name.find_first_of(" \t\r\n") != std::string::npos) {
      throw std::invalid_argument("WriteBenchmarkTxt: name " + Quoted(result.name) +
                                  " is empty or holds white space (the layout is space-separated)");
    }
    Eigen::Vector4d q;
    Eigen::Vector3d t;
    ToColmap(result.cam_from_world, &q, &t);
    if (!q.allFinite() || !t.allFinite()) {
      throw std::invalid_argument("WriteBenchmarkTxt: result " + Quoted(result.name) + ": non-finite pose");
    }
    out << result.name << ' ' << q[0] << ' ' << q[1] << ' ' << q[2] << ' ' << q[3] << ' ' << t[0] << ' ' << t[1]
        << ' ' << t[2] << '\n';
  }
  out.close();
  if (!out) throw FormatError(path, "file", "write failed");
}

}  // namespace ugs
