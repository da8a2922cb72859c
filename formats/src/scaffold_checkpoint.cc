// The checkpoint folder: cfg_args, the iteration folders, the choice of MLP
// layout, and the final validation. The parts live in cfg_args.cc,
// scaffold_ply.cc and scaffold_mlps.cc.
#include "ugs/formats/scaffold_checkpoint.h"

#include <algorithm>
#include <charconv>
#include <filesystem>

#include "cfg_args.h"
#include "scaffold_parts.h"
#include "ugs/formats/error.h"

namespace ugs {
namespace {

namespace fs = std::filesystem;

// N of a folder named iteration_<N> (digits only), or -1.
int IterationNumber(const std::string& name) {
  constexpr std::string_view kPrefix = "iteration_";
  if (!std::string_view(name).starts_with(kPrefix) || name.size() == kPrefix.size()) return -1;
  int n = -1;
  const char* first = name.data() + kPrefix.size();
  const char* last = name.data() + name.size();
  const auto [end, ec] = std::from_chars(first, last, n);
  if (ec != std::errc() || end != last || *first == '-' || *first == '+') return -1;
  return n;
}

std::vector<int> ListIterations(const fs::path& point_cloud) {
  std::vector<int> out;
  std::error_code error;
  for (fs::directory_iterator it(point_cloud, error), end; !error && it != end; it.increment(error)) {
    std::error_code type_error;
    if (!it->is_directory(type_error)) continue;
    if (const int n = IterationNumber(it->path().filename().string()); n >= 0) out.push_back(n);
  }
  std::sort(out.begin(), out.end());
  out.erase(std::unique(out.begin(), out.end()), out.end());
  return out;
}

std::string IterationList(const std::vector<int>& iterations) {
  std::string out;
  for (int n : iterations) out += (out.empty() ? "" : ", ") + std::string("iteration_") + std::to_string(n);
  return out;
}

int ChooseIteration(const fs::path& point_cloud, const std::vector<int>& iterations, int requested) {
  if (iterations.empty())
    throw FormatError(point_cloud.string(), "iteration_*", "no iteration_<N> folder (nothing was saved)");
  if (requested == -1) return iterations.back();
  if (std::find(iterations.begin(), iterations.end(), requested) == iterations.end())
    throw FormatError(point_cloud.string(), "iteration_" + std::to_string(requested),
                      "not present (present: " + IterationList(iterations) + ")");
  return requested;
}

void RequireFolder(const fs::path& path, const std::string& why) {
  std::error_code error;
  if (!fs::exists(path, error)) throw FormatError(path.string(), "folder", "missing (" + why + ")");
  if (!fs::is_directory(path, error)) throw FormatError(path.string(), "folder", "not a folder");
}

// Split files win when both layouts are there: the reference's
// load_mlp_checkpoints defaults to mode='split'.
std::string ReadMlps(const fs::path& folder, ScaffoldGsModel* model, std::vector<std::string>* files) {
  std::error_code error;
  const fs::path unite = folder / "checkpoints.pth";
  if (!fs::exists(folder / "opacity_mlp.pt", error) && fs::exists(unite, error)) {
    scaffold::ReadUniteMlps(unite.string(), model);
    files->push_back(unite.string());
    return "unite";
  }
  scaffold::ReadSplitMlps(folder.string(), model, files);
  return "split";
}

}  // namespace

bool IsScaffoldCheckpoint(const std::string& path) {
  std::error_code error;
  const fs::path folder(path);
  if (!fs::is_directory(folder, error) || !fs::is_regular_file(folder / "cfg_args", error)) return false;
  return !ListIterations(folder / "point_cloud").empty();
}

ScaffoldGsModel ReadScaffoldCheckpoint(const std::string& folder, const ScaffoldCheckpointOptions& options,
                                       ScaffoldCheckpointInfo* info) {
  const fs::path root(folder);
  RequireFolder(root, "a Scaffold-GS model folder holds cfg_args and point_cloud/");
  ScaffoldCheckpointInfo found;
  found.folder = folder;
  ScaffoldGsModel model;
  const fs::path cfg = root / "cfg_args";
  model.config = cfg_args::ReadCfgArgs(cfg.string());
  found.files.push_back(cfg.string());

  const fs::path point_cloud = root / "point_cloud";
  RequireFolder(point_cloud, "Scene.save writes point_cloud/iteration_<N>/");
  found.iterations = ListIterations(point_cloud);
  found.iteration = ChooseIteration(point_cloud, found.iterations, options.iteration);
  const fs::path iteration = point_cloud / ("iteration_" + std::to_string(found.iteration));

  const fs::path ply = iteration / "point_cloud.ply";
  scaffold::ReadAnchorPly(ply.string(), &model);
  found.files.push_back(ply.string());
  found.mlp_layout = ReadMlps(iteration, &model, &found.files);

  if (const std::string problem = model.Validate(); !problem.empty())
    throw FormatError(iteration.string(), "model", problem);
  if (info != nullptr) *info = std::move(found);
  return model;
}

}  // namespace ugs
