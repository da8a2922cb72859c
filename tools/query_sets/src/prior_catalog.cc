// The shared prior files and their error references (ugs/query_sets/prior_catalog.h).
#include "ugs/query_sets/prior_catalog.h"

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <filesystem>
#include <stdexcept>
#include <tuple>
#include <unordered_map>

namespace ugs {
namespace {

namespace fs = std::filesystem;

struct DatasetLayout {
  const char* folder;       // under gscpr_coarse_poses/<estimator>/
  const char* file_prefix;  // poses_<prefix><scene>_.txt
  const char* pgt_folder;   // under visloc_pgt/pgt/sfm/, or nullptr
};

constexpr DatasetLayout kDatasets[] = {
    {"7Scenes_pgt", "poses_pgt_7scenes_", "7scenes"},
    {"12Scenes_pgt", "poses_pgt_12scenes_", "12scenes"},
    {"Cambridge", "poses_Cambridge_", nullptr},
};

// Cambridge's priors without error columns are measured against these (at
// most two: the note counts the choices per estimator).
constexpr const char* kCambridgeReferences[] = {"glace", "ace"};

std::string Lower(std::string text) {
  for (char& c : text) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return text;
}

const DatasetLayout* FindLayout(const std::string& folder) {
  for (const DatasetLayout& layout : kDatasets)
    if (folder == layout.folder) return &layout;
  return nullptr;
}

std::vector<std::string> Split(const std::string& text, char separator) {
  std::vector<std::string> parts;
  std::size_t start = 0;
  for (std::size_t end; (end = text.find(separator, start)) != std::string::npos; start = end + 1) {
    parts.push_back(text.substr(start, end - start));
  }
  parts.push_back(text.substr(start));
  return parts;
}

std::string Metres(double value) {
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%.3f m", value);
  return buffer;
}

PriorErrorDistribution AgainstTruth(const PriorSource& source, const std::vector<PoseLine>& priors) {
  PriorErrorDistribution distribution;
  distribution.reference = ErrorReference::kPseudoGroundTruth;
  const PriorJoin join = JoinPriorsWithTruth(priors, ReadPoseLines(source.truth_path));
  if (join.errors.empty()) {
    throw std::invalid_argument(source.prior_path + ": no image name matches the ground truth " + source.truth_path);
  }
  distribution.errors = join.errors;
  const fs::path truth(source.truth_path);
  distribution.reference_note = "pgt/" + truth.parent_path().parent_path().filename().string() + "/" +
                                truth.parent_path().filename().string() + "/" + truth.filename().string() + ", " +
                                std::to_string(join.errors.size()) + "/" + std::to_string(join.priors) + " joined";
  return distribution;
}

// Per image, the pose of whichever reference estimator reports the smaller
// own translation error for it (its error column): the bound on how much the
// reference's error can leak into the measured one is then that smaller error.
PriorErrorDistribution AgainstReferenceEstimator(const std::string& priors_dir, const PriorSource& source,
                                                 const std::vector<PoseLine>& priors) {
  struct Candidate {
    const PoseLine* line;
    double own_error_m;
    const char* estimator;
  };
  std::vector<std::vector<PoseLine>> references;
  std::vector<const char*> used;
  for (const char* estimator : kCambridgeReferences) {
    const fs::path path =
        fs::path(priors_dir) / "gscpr_coarse_poses" / estimator / source.dataset / fs::path(source.prior_path).filename();
    if (Lower(source.estimator) == estimator || !fs::exists(path)) continue;
    std::vector<PoseLine> lines = ReadPoseLines(path.string());
    if (lines.empty() || lines.front().extra.size() < 2) continue;  // no own error to choose by
    references.push_back(std::move(lines));
    used.push_back(estimator);
  }
  if (references.empty()) {
    throw std::invalid_argument(source.prior_path + ": no ground truth and no reference estimator (ace, glace) with error "
                                "columns for this scene");
  }
  std::unordered_map<std::string, Candidate> best;
  for (std::size_t r = 0; r < references.size(); ++r) {
    for (const PoseLine& line : references[r]) {
      const Candidate candidate{&line, line.extra[1], used[r]};
      const auto [it, inserted] = best.emplace(NormalizeImageName(line.name), candidate);
      if (!inserted && candidate.own_error_m < it->second.own_error_m) it->second = candidate;
    }
  }
  PriorErrorDistribution distribution;
  distribution.reference = ErrorReference::kReferenceEstimator;
  std::vector<PriorError> reference_errors;
  std::size_t chosen[2] = {0, 0};
  for (const PoseLine& prior : priors) {
    const std::string key = NormalizeImageName(prior.name);
    const auto it = best.find(key);
    if (it == best.end()) continue;
    distribution.errors.push_back(MakePriorError(key, prior.cam_from_world, it->second.line->cam_from_world));
    PriorError own;
    own.translation_m = it->second.own_error_m;
    reference_errors.push_back(own);
    ++chosen[std::string(it->second.estimator) == used.front() ? 0 : 1];
  }
  if (distribution.errors.empty()) {
    throw std::invalid_argument(source.prior_path + ": no image name matches the reference estimators' files");
  }
  std::string choice;
  for (std::size_t r = 0; r < used.size(); ++r) {
    choice += (r == 0 ? "" : ", ") + std::string(used[r]) + " " + std::to_string(chosen[r]);
  }
  distribution.reference_note = "per image the better of " + std::string(used.front()) +
                                (used.size() > 1 ? std::string("/") + used[1] : std::string()) +
                                " by their own error columns (" + choice + "; the reference's own median error " +
                                Metres(ComputeErrorStats(reference_errors).median_translation_m) + ", p90 " +
                                Metres(ComputeErrorStats(reference_errors).p90_translation_m) + "), " +
                                std::to_string(distribution.errors.size()) + "/" + std::to_string(priors.size()) +
                                " joined";
  return distribution;
}

}  // namespace

std::vector<PriorSource> ListPriorSources(const std::string& priors_dir) {
  std::vector<PriorSource> sources;
  const fs::path root = fs::path(priors_dir) / "gscpr_coarse_poses";
  std::error_code error;
  if (!fs::is_directory(root, error)) return sources;
  for (const fs::directory_entry& estimator : fs::directory_iterator(root)) {
    if (!estimator.is_directory()) continue;
    for (const DatasetLayout& layout : kDatasets) {
      const fs::path folder = estimator.path() / layout.folder;
      if (!fs::is_directory(folder, error)) continue;
      for (const fs::directory_entry& file : fs::directory_iterator(folder)) {
        const std::string filename = file.path().filename().string();
        const std::string prefix = layout.file_prefix, suffix = "_.txt";
        if (filename.size() <= prefix.size() + suffix.size() || filename.rfind(prefix, 0) != 0 ||
            filename.compare(filename.size() - suffix.size(), suffix.size(), suffix) != 0) {
          continue;
        }
        PriorSource source;
        source.estimator = estimator.path().filename().string();
        source.dataset = layout.folder;
        source.scene = filename.substr(prefix.size(), filename.size() - prefix.size() - suffix.size());
        source.prior_path = file.path().string();
        if (layout.pgt_folder != nullptr) {
          const fs::path truth =
              fs::path(priors_dir) / "visloc_pgt" / "pgt" / "sfm" / layout.pgt_folder / (source.scene + "_test.txt");
          if (fs::exists(truth, error)) source.truth_path = truth.string();
        }
        sources.push_back(std::move(source));
      }
    }
  }
  std::sort(sources.begin(), sources.end(), [](const PriorSource& a, const PriorSource& b) {
    return std::tie(a.estimator, a.dataset, a.scene) < std::tie(b.estimator, b.dataset, b.scene);
  });
  return sources;
}

std::string CanonicalPriorDataset(const std::string& name) {
  const std::string lower = Lower(name);
  for (const DatasetLayout& layout : kDatasets) {
    const std::string folder = Lower(layout.folder);
    const std::string short_name = folder.substr(0, folder.find('_'));  // "7scenes", "12scenes", "cambridge"
    if (lower == folder || lower == short_name) return layout.folder;
  }
  throw std::invalid_argument("unknown prior dataset \"" + name + "\" (expected 7Scenes_pgt, 12Scenes_pgt or Cambridge)");
}

PriorErrorDistribution LoadPriorErrors(const std::string& priors_dir, const PriorSource& source) {
  const std::vector<PoseLine> priors = ReadPoseLines(source.prior_path);
  PriorErrorDistribution distribution;
  if (!source.truth_path.empty()) {
    distribution = AgainstTruth(source, priors);
  } else if (FindLayout(source.dataset) != nullptr && FindLayout(source.dataset)->pgt_folder != nullptr) {
    throw std::invalid_argument(source.prior_path + ": its pseudo ground truth (visloc_pgt/pgt/sfm) is missing");
  } else if (!priors.empty() && priors.front().extra.size() >= 2) {
    distribution.reference = ErrorReference::kErrorColumns;
    distribution.errors = PriorErrorsFromColumns(priors);
    distribution.reference_note = "own error columns (magnitudes only)";
  } else {
    distribution = AgainstReferenceEstimator(priors_dir, source, priors);
  }
  distribution.estimator = source.estimator;
  distribution.dataset = source.dataset;
  distribution.scene = source.scene;
  distribution.sources = {source};
  distribution.source_of_error.assign(distribution.errors.size(), 0);
  return distribution;
}

PriorErrorDistribution LoadPriorErrorDistribution(const std::string& priors_dir, const std::string& spec) {
  const std::vector<std::string> parts = Split(spec, '/');
  if (parts.size() < 2 || parts.size() > 3 || parts[0].empty() || parts[1].empty() ||
      (parts.size() == 3 && parts[2].empty())) {
    throw std::invalid_argument("prior error spec \"" + spec + "\": expected ESTIMATOR/DATASET[/SCENE], e.g. dfnet/7Scenes_pgt/chess");
  }
  const std::string estimator = Lower(parts[0]);
  const std::string dataset = CanonicalPriorDataset(parts[1]);
  const std::string scene = parts.size() == 3 ? Lower(parts[2]) : "";
  const std::vector<PriorSource> sources = ListPriorSources(priors_dir);
  PriorErrorDistribution combined;
  std::string available, first_scene;
  int scenes = 0;
  for (const PriorSource& source : sources) {
    if (source.dataset == dataset && Lower(source.estimator) == estimator) {
      available += (available.empty() ? "" : ", ") + source.scene;
    }
    if (Lower(source.estimator) != estimator || source.dataset != dataset ||
        (!scene.empty() && Lower(source.scene) != scene)) {
      continue;
    }
    PriorErrorDistribution one = LoadPriorErrors(priors_dir, source);
    if (combined.errors.empty()) {
      combined.estimator = one.estimator;
      combined.dataset = one.dataset;
      combined.scene = scene.empty() ? "" : one.scene;
      combined.reference = one.reference;
      combined.reference_note = one.reference_note;
      first_scene = one.scene;
    }
    ++scenes;
    combined.errors.insert(combined.errors.end(), one.errors.begin(), one.errors.end());
    combined.source_of_error.insert(combined.source_of_error.end(), one.errors.size(),
                                    static_cast<int>(combined.sources.size()));
    combined.sources.push_back(source);
  }
  // One rule per dataset (see the header), so every scene's reference is of
  // the same kind as the first one's.
  if (scenes > 1) {
    combined.reference_note =
        std::to_string(scenes) + " scenes, each as " + first_scene + ": " + combined.reference_note;
  }
  if (combined.errors.empty()) {
    if (sources.empty()) throw std::invalid_argument("no prior files under " + priors_dir + "/gscpr_coarse_poses");
    throw std::invalid_argument("no prior files for \"" + spec + "\" under " + priors_dir +
                                (available.empty() ? std::string(" (no such estimator for this dataset)")
                                                   : " (scenes: " + available + ")"));
  }
  return combined;
}

}  // namespace ugs
