// Q.json reader and writer (docs/queries.md).
#include "ugs/formats/queries.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <stdexcept>
#include <unordered_set>

#include "json_util.h"
#include "ugs/formats/error.h"

namespace ugs {
namespace {

namespace fs = std::filesystem;
using json_util::Field;
using json_util::ReadDistortion;

constexpr const char* kFormat = "ugs-queries";
constexpr int kVersion = 1;

std::string Quoted(const std::string& text) { return "\"" + text + "\""; }

PinholeCamera ReadCamera(const Field& field, const std::string& query) {
  PinholeCamera camera;
  camera.width = field["width"].Int();
  camera.height = field["height"].Int();
  camera.fx = field["fx"].Number();
  camera.fy = field["fy"].Number();
  camera.cx = field["cx"].Number();
  camera.cy = field["cy"].Number();
  if (const auto distortion = field.Optional("distortion")) camera.distortion = ReadDistortion(*distortion);
  if (const std::string problem = camera.Validate(); !problem.empty()) {
    field.Fail("query " + Quoted(query) + ": invalid camera: " + problem);
  }
  return camera;
}

Query ReadQuery(const Field& field, const fs::path& folder) {
  Query query;
  const Field name = field["name"];
  query.name = name.String();
  if (query.name.empty()) name.Fail("query names must not be empty");
  const Field image = field["image"];
  const std::string image_path = image.String();
  if (image_path.empty()) image.Fail("query " + Quoted(query.name) + ": empty image path");
  const fs::path image_fs(image_path);
  query.image_path = image_fs.is_absolute() ? image_path : (folder / image_fs).lexically_normal().string();
  query.camera = ReadCamera(field["camera"], query.name);
  const Field priors = field["priors"];
  for (std::size_t i = 0; i < priors.ArraySize(); ++i) {
    const Field prior = priors[i];
    PosePrior pose_prior;
    pose_prior.cam_from_world = json_util::ReadUnitPose(prior["cam_from_world"], "query " + Quoted(query.name));
    if (const auto source = prior.Optional("source")) pose_prior.source = source->String();
    query.priors.push_back(std::move(pose_prior));
  }
  if (field.Has("ground_truth")) {
    query.ground_truth = json_util::ReadUnitPose(field["ground_truth"]["cam_from_world"], "query " + Quoted(query.name));
  }
  return query;
}

nlohmann::ordered_json PoseJson(const Rigid3d& cam_from_world, const std::string& what) {
  Eigen::Vector4d q;
  Eigen::Vector3d t;
  ToColmap(cam_from_world, &q, &t);
  // JSON has no NaN: nlohmann would write null and the file would not read back.
  if (!q.allFinite() || !t.allFinite()) throw std::invalid_argument("WriteQueries: " + what + ": non-finite pose");
  return {{"qvec", {q[0], q[1], q[2], q[3]}}, {"tvec", {t[0], t[1], t[2]}}};
}

nlohmann::ordered_json CameraJson(const PinholeCamera& camera, const std::string& query) {
  if (const std::string problem = camera.Validate(); !problem.empty()) {
    throw std::invalid_argument("WriteQueries: query " + Quoted(query) + ": " + problem);
  }
  nlohmann::ordered_json json = {{"width", camera.width}, {"height", camera.height}, {"fx", camera.fx},
                                 {"fy", camera.fy},       {"cx", camera.cx},         {"cy", camera.cy}};
  const Distortion& d = camera.distortion;
  if (!d.IsZero()) json["distortion"] = json_util::DistortionJson<nlohmann::ordered_json>(d);
  return json;
}

// Relative to folder when the path lies below it, absolute otherwise.
std::string PathForFile(const std::string& image_path, const fs::path& folder) {
  const fs::path image = fs::absolute(image_path).lexically_normal();
  const fs::path relative = image.lexically_relative(folder);
  if (!relative.empty() && *relative.begin() != "..") return relative.generic_string();
  return image.generic_string();
}

}  // namespace

Rigid3d CamFromWorldFromUnitQuaternion(const Eigen::Vector4d& qvec_wxyz, const Eigen::Vector3d& tvec) {
  if (!qvec_wxyz.allFinite() || !tvec.allFinite()) throw std::invalid_argument("non-finite pose");
  const double norm = qvec_wxyz.norm();
  if (norm == 0) throw std::invalid_argument("zero quaternion");
  if (std::abs(norm - 1) > kQuaternionNormTolerance) {
    std::ostringstream message;
    message << "quaternion (w, x, y, z) has norm " << norm << ", not 1 within " << kQuaternionNormTolerance;
    throw std::invalid_argument(message.str());
  }
  return CamFromWorldFromColmap(qvec_wxyz, tvec);
}

QuerySet ReadQueries(const std::string& path) {
  const nlohmann::json document = json_util::ReadFile(path);
  const Field root(document, path);
  const Field format = root["format"];
  if (format.String() != kFormat) format.Fail(std::string("expected \"") + kFormat + "\"");
  const Field version = root["version"];
  if (version.Int() != kVersion) version.Fail("unsupported version (this reader knows 1)");
  const fs::path folder = fs::absolute(path).parent_path();
  QuerySet set;
  const Field queries = root["queries"];
  std::unordered_set<std::string> names;
  for (std::size_t i = 0; i < queries.ArraySize(); ++i) {
    Query query = ReadQuery(queries[i], folder);
    if (!names.insert(query.name).second) {
      queries[i]["name"].Fail("duplicate query name " + Quoted(query.name));
    }
    set.queries.push_back(std::move(query));
  }
  return set;
}

void WriteQueries(const std::string& path, const QuerySet& set) {
  const fs::path folder = fs::absolute(path).parent_path().lexically_normal();
  nlohmann::ordered_json queries = nlohmann::ordered_json::array();
  std::unordered_set<std::string> names;
  for (const Query& query : set.queries) {
    if (query.name.empty()) throw std::invalid_argument("WriteQueries: empty query name");
    if (!names.insert(query.name).second) {
      throw std::invalid_argument("WriteQueries: duplicate query name " + Quoted(query.name));
    }
    if (query.image_path.empty()) {
      throw std::invalid_argument("WriteQueries: query " + Quoted(query.name) + ": empty image path");
    }
    nlohmann::ordered_json priors = nlohmann::ordered_json::array();
    for (std::size_t i = 0; i < query.priors.size(); ++i) {
      const std::string what = "query " + Quoted(query.name) + " prior " + std::to_string(i);
      priors.push_back({{"cam_from_world", PoseJson(query.priors[i].cam_from_world, what)},
                        {"source", query.priors[i].source}});
    }
    nlohmann::ordered_json entry = {{"name", query.name},
                                    {"image", PathForFile(query.image_path, folder)},
                                    {"camera", CameraJson(query.camera, query.name)},
                                    {"priors", std::move(priors)}};
    if (query.ground_truth) {
      entry["ground_truth"] = {
          {"cam_from_world", PoseJson(*query.ground_truth, "query " + Quoted(query.name) + " ground truth")}};
    }
    queries.push_back(std::move(entry));
  }
  const nlohmann::ordered_json document = {{"format", kFormat}, {"version", kVersion}, {"queries", std::move(queries)}};
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) throw FormatError(path, "file", "cannot be opened for writing");
  out << document.dump(2) << '\n';
  out.close();
  if (!out) throw FormatError(path, "file", "write failed");
}

}  // namespace ugs
