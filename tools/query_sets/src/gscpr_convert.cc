// GS-CPR coarse poses -> Q.json (ugs/query_sets/gscpr_convert.h).
#include "ugs/query_sets/gscpr_convert.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <unordered_map>

#include "ugs/query_sets/prior_errors.h"
#include "ugs/formats/error.h"

namespace ugs {
namespace {

namespace fs = std::filesystem;

std::string Lower(std::string text) {
  for (char& c : text) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return text;
}

// Replaces the first separator before "frame" ("seq-03-frame-..." ->
// "seq-03/frame-..."); the key uses '-' for every separator.
std::string WithFrameSeparator(const std::string& key, const std::string& marker, char separator,
                               const std::string& name) {
  const std::size_t at = key.find(marker);
  if (at == std::string::npos || at == 0) {
    throw std::invalid_argument("image name \"" + name + "\" does not look like \"<sequence>" + marker + "...\"");
  }
  std::string result = key;
  result[at] = separator;
  return result;
}

double ReadCalibrationFocal(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw FormatError(path, "file", "cannot be opened for reading (Cambridge per-image focal)");
  double focal = 0;
  if (!(in >> focal) || !std::isfinite(focal) || focal <= 0) {
    throw FormatError(path, "focal", "expected one positive number (the focal at 480 px height)");
  }
  return focal;
}

// The focal of one image by the dataset's rule; fills rule once.
double FocalFor(const GscprConvertOptions& options, const std::string& name, const PoseLine* truth,
                std::string* rule) {
  if (options.focal > 0) {
    *rule = "--focal";
    return options.focal;
  }
  switch (options.dataset) {
    case BenchmarkDataset::k7Scenes:
      *rule = "7-Scenes per-scene focal (" + options.scene + ")";
      return SevenScenesFocal(options.scene);
    case BenchmarkDataset::k12Scenes:
      if (truth == nullptr || truth->extra.empty()) {
        throw std::invalid_argument("12-Scenes image \"" + name +
                                    "\": no focal (give --ground-truth with the pgt's f column, or --focal)");
      }
      *rule = "the ground truth's f column";
      return truth->extra.front();
    case BenchmarkDataset::kCambridge: {
      if (options.calibration_dir.empty()) {
        throw std::invalid_argument("Cambridge image \"" + name +
                                    "\": no focal (give --calibration with ACE's per-image calibration files, or "
                                    "--focal)");
      }
      std::string file = FlatImageName(options.dataset, name);
      file = file.substr(0, file.rfind('.')) + ".txt";
      *rule = "ACE calibration files x 2.25";
      return ReadCalibrationFocal((fs::path(options.calibration_dir) / file).string()) * (1080.0 / 480.0);
    }
  }
  throw std::invalid_argument("unknown dataset");
}

}  // namespace

BenchmarkDataset ParseBenchmarkDataset(const std::string& name) {
  const std::string lower = Lower(name);
  if (lower == "7scenes" || lower == "7scenes_pgt") return BenchmarkDataset::k7Scenes;
  if (lower == "12scenes" || lower == "12scenes_pgt") return BenchmarkDataset::k12Scenes;
  if (lower == "cambridge") return BenchmarkDataset::kCambridge;
  throw std::invalid_argument("unknown dataset \"" + name + "\" (expected 7scenes, 12scenes or cambridge)");
}

const char* BenchmarkDatasetName(BenchmarkDataset dataset) {
  switch (dataset) {
    case BenchmarkDataset::k7Scenes:
      return "7scenes";
    case BenchmarkDataset::k12Scenes:
      return "12scenes";
    case BenchmarkDataset::kCambridge:
      return "cambridge";
  }
  return "7scenes";
}

double SevenScenesFocal(const std::string& scene) {
  static const std::unordered_map<std::string, double> kFocal = {
      {"chess", 526.22},     {"fire", 526.903},       {"heads", 527.745}, {"office", 525.143},
      {"pumpkin", 525.647}, {"redkitchen", 525.505}, {"stairs", 525.505}};
  const auto it = kFocal.find(Lower(scene));
  if (it == kFocal.end()) {
    throw std::invalid_argument("unknown 7-Scenes scene \"" + scene +
                                "\" (chess, fire, heads, office, pumpkin, redkitchen, stairs)");
  }
  return it->second;
}

PinholeCamera BenchmarkCamera(BenchmarkDataset dataset, double focal) {
  PinholeCamera camera;
  switch (dataset) {
    case BenchmarkDataset::k7Scenes:
      camera.width = 640, camera.height = 480;
      break;
    case BenchmarkDataset::k12Scenes:
      camera.width = 1296, camera.height = 968;
      break;
    case BenchmarkDataset::kCambridge:
      camera.width = 1920, camera.height = 1080;
      break;
  }
  camera.fx = camera.fy = focal;
  camera.cx = 0.5 * (camera.width - 1);
  camera.cy = 0.5 * (camera.height - 1);
  return camera;
}

std::string DatasetImageName(BenchmarkDataset dataset, const std::string& name) {
  const std::string key = NormalizeImageName(name);
  switch (dataset) {
    case BenchmarkDataset::k7Scenes:
      return WithFrameSeparator(key, "-frame-", '/', name);
    case BenchmarkDataset::k12Scenes:
      return "data/" + key;
    case BenchmarkDataset::kCambridge:
      return WithFrameSeparator(key, "-frame", '/', name);
  }
  return key;
}

std::string FlatImageName(BenchmarkDataset dataset, const std::string& name) {
  const std::string key = NormalizeImageName(name);
  if (dataset == BenchmarkDataset::kCambridge) return WithFrameSeparator(key, "-frame", '_', name);
  if (dataset == BenchmarkDataset::k7Scenes) WithFrameSeparator(key, "-frame-", '/', name);  // checks the form
  return key;
}

std::string GscprConvertOptions::Validate() const {
  if (coarse_path.empty()) return "coarse_path is empty";
  if (images_root.empty()) return "images_root is empty";
  if (source.empty()) return "source is empty";
  if (!std::isfinite(focal) || focal < 0) return "focal must be > 0 (or 0: by the dataset's rule)";
  if (dataset == BenchmarkDataset::k7Scenes && focal == 0) {
    try {
      SevenScenesFocal(scene);
    } catch (const std::invalid_argument& e) {
      return std::string("scene: ") + e.what();
    }
  }
  return "";
}

QuerySet ConvertGscprPriors(const GscprConvertOptions& options, GscprConvertSummary* summary) {
  if (const std::string problem = options.Validate(); !problem.empty()) {
    throw std::invalid_argument("ConvertGscprPriors: " + problem);
  }
  const std::vector<PoseLine> priors = ReadPoseLines(options.coarse_path);
  std::vector<PoseLine> truths;
  if (!options.ground_truth_path.empty()) truths = ReadPoseLines(options.ground_truth_path);
  std::unordered_map<std::string, const PoseLine*> truth_by_key;
  for (const PoseLine& truth : truths) truth_by_key.emplace(NormalizeImageName(truth.name), &truth);

  GscprConvertSummary local;
  local.ground_truth_lines = truths.size();
  local.focal_min = std::numeric_limits<double>::infinity();
  local.focal_max = 0;
  QuerySet set;
  for (const PoseLine& prior : priors) {
    const auto truth = truth_by_key.find(NormalizeImageName(prior.name));
    const PoseLine* truth_line = truth == truth_by_key.end() ? nullptr : truth->second;
    Query query;
    // The pgt's own spelling when there is one, else the dataset's layout.
    query.name = truth_line != nullptr ? truth_line->name : DatasetImageName(options.dataset, prior.name);
    const std::string file =
        options.flat_names ? FlatImageName(options.dataset, prior.name) : DatasetImageName(options.dataset, prior.name);
    query.image_path = (fs::path(options.images_root) / file).lexically_normal().string();
    const double focal = FocalFor(options, prior.name, truth_line, &local.focal_rule);
    query.camera = BenchmarkCamera(options.dataset, focal);
    local.focal_min = std::min(local.focal_min, focal);
    local.focal_max = std::max(local.focal_max, focal);
    query.priors.push_back({prior.cam_from_world, options.source});
    if (truth_line != nullptr) {
      query.ground_truth = truth_line->cam_from_world;
      ++local.with_ground_truth;
    }
    set.queries.push_back(std::move(query));
  }
  local.priors = priors.size();
  if (priors.empty()) local.focal_min = 0;
  if (summary != nullptr) *summary = local;
  return set;
}

}  // namespace ugs
