#include "ugs/formats/camera_set.h"

#include <filesystem>
#include <string>

#include "ugs/formats/error.h"
#include "ugs/formats/inria_cameras.h"

namespace ugs {
namespace {

namespace fs = std::filesystem;

bool HasColmapCameras(const fs::path& folder) {
  return fs::is_regular_file(folder / "cameras.bin") || fs::is_regular_file(folder / "cameras.txt");
}

}  // namespace

// A file named cameras.json is the INRIA trainer's; any other .json file is a
// transforms.json. A folder is a COLMAP model itself, or a COLMAP project
// (<folder>/sparse/0, or <folder>/0 for a sparse/ folder), or a NeRF scene
// folder with a transforms.json, or an INRIA trainer's output folder with a
// cameras.json, checked in that order.
CameraSet ReadCameraSet(const std::string& path) {
  const fs::path p(path);
  if (!fs::exists(p)) throw FormatError(path, "path", "does not exist");
  if (fs::is_regular_file(p)) {
    if (p.filename() == "cameras.json") return ReadInriaCamerasJson(path);
    if (p.extension() == ".json") return ReadTransformsJson(path);
    throw FormatError(path, "path",
                      "not a transforms.json (.json) file, an INRIA cameras.json or a COLMAP model folder");
  }
  for (const fs::path& folder : {p, p / "sparse" / "0", p / "0"}) {
    if (HasColmapCameras(folder)) return ReadColmapModel(folder.string());
  }
  if (fs::is_regular_file(p / "transforms.json")) {
    return ReadTransformsJson((p / "transforms.json").string());
  }
  if (fs::is_regular_file(p / "cameras.json")) {
    return ReadInriaCamerasJson((p / "cameras.json").string());
  }
  throw FormatError(path, "path",
                    "no COLMAP model (cameras.bin or cameras.txt in the folder, sparse/0 or 0), "
                    "no transforms.json and no INRIA cameras.json");
}

}  // namespace ugs
