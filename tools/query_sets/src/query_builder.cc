// Query sets with drawn priors (ugs/query_sets/query_builder.h).
#include "ugs/query_sets/query_builder.h"

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "ugs/eval/pose_eval.h"
#include "ugs/formats/error.h"

namespace ugs {
namespace {

namespace fs = std::filesystem;

std::vector<std::string> StringArray(const nlohmann::json& document, const std::string& path, const char* key) {
  const nlohmann::json* query = nullptr;
  if (document.is_object() && document.contains("files") && document["files"].is_object() &&
      document["files"].contains("query") && document["files"]["query"].is_object()) {
    query = &document["files"]["query"];
  }
  if (query == nullptr || !query->contains(key) || !(*query)[key].is_array()) {
    throw FormatError(path, std::string("files.query.") + key, "missing or not an array of file names");
  }
  std::vector<std::string> values;
  for (const nlohmann::json& value : (*query)[key]) {
    if (!value.is_string()) throw FormatError(path, std::string("files.query.") + key, "expected file names");
    values.push_back(value.get<std::string>());
  }
  return values;
}

}  // namespace

std::vector<PosedImage> ReadSynthSceneQueries(const std::string& scene_dir) {
  const std::string path = (fs::path(scene_dir) / "scene.json").string();
  std::ifstream in(path, std::ios::binary);
  if (!in) throw FormatError(path, "file", "cannot be opened for reading (is this a `ugs-map synth` folder?)");
  nlohmann::json document;
  try {
    document = nlohmann::json::parse(in);
  } catch (const nlohmann::json::exception& e) {
    throw FormatError(path, "json", std::string("not valid JSON: ") + e.what());
  }
  const std::vector<std::string> cameras = StringArray(document, path, "cameras");
  const std::vector<std::string> images = StringArray(document, path, "images");
  if (cameras.size() != images.size()) {
    throw FormatError(path, "files.query", std::to_string(cameras.size()) + " cameras but " +
                                               std::to_string(images.size()) + " images");
  }
  std::vector<PosedImage> posed;
  for (std::size_t i = 0; i < cameras.size(); ++i) {
    const CameraJson camera = ReadCameraJson((fs::path(scene_dir) / cameras[i]).string());
    PosedImage image;
    image.name = fs::path(images[i]).stem().string();
    image.image_path = (fs::path(scene_dir) / images[i]).lexically_normal().string();
    image.camera = camera.camera;
    image.cam_from_world = camera.cam_from_world;
    posed.push_back(std::move(image));
  }
  return posed;
}

std::string MakeQueriesOptions::Validate() const {
  if (priors_per_query < 1) return "priors_per_query must be >= 1, got " + std::to_string(priors_per_query);
  return draw.Validate();
}

QuerySet MakeQueriesWithDrawnPriors(const std::vector<PosedImage>& images, const PriorErrorDistribution& errors,
                                    const MakeQueriesOptions& options, MakeQueriesSummary* summary) {
  if (const std::string problem = options.Validate(); !problem.empty()) {
    throw std::invalid_argument("MakeQueriesWithDrawnPriors: " + problem);
  }
  const std::string source = options.source.empty() ? "drawn:" + errors.Label() : options.source;
  QuerySet set;
  MakeQueriesSummary local;
  for (std::size_t i = 0; i < images.size(); ++i) {
    const PosedImage& image = images[i];
    Query query;
    query.name = image.name;
    query.image_path = image.image_path;
    query.camera = image.camera;
    query.ground_truth = image.cam_from_world;
    for (int k = 0; k < options.priors_per_query; ++k) {
      const DrawnPrior drawn = DrawPrior(errors, image.cam_from_world, i, k, options.draw);
      query.priors.push_back({drawn.cam_from_world, source});
      local.drawn_errors.push_back(MakePriorError(image.name, drawn.cam_from_world, image.cam_from_world));
    }
    local.priors += query.priors.size();
    set.queries.push_back(std::move(query));
  }
  local.queries = set.queries.size();
  if (summary != nullptr) *summary = std::move(local);
  return set;
}

}  // namespace ugs
