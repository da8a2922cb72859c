#include "ugs/formats/map_source.h"

#include <filesystem>

#include "ugs/formats/error.h"
#include "ugs/formats/scaffold_checkpoint.h"
#include "ugs/formats/splat_io.h"

namespace ugs {

MapSourceKind DetectMapSource(const std::string& path) {
  std::error_code error;
  const auto status = std::filesystem::status(path, error);
  if (error || !std::filesystem::exists(status)) throw FormatError(path, "file", "cannot open: no such file or folder.");
  if (std::filesystem::is_directory(status)) {
    if (!IsScaffoldCheckpoint(path))
      throw FormatError(path, "folder",
                        "not a Scaffold-GS output folder (it needs cfg_args and point_cloud/iteration_N/).");
    return MapSourceKind::kScaffoldCheckpoint;
  }
  return IsMapFile(path) ? MapSourceKind::kMapFile : MapSourceKind::kSplatFile;
}

UncertaintyMap ReadMapSource(const std::string& path, const MapSourceOptions& options, MapSource* source) {
  MapSource found;
  found.kind = DetectMapSource(path);
  UncertaintyMap map;
  switch (found.kind) {
    case MapSourceKind::kMapFile:
      map = ReadMapFile(path);
      found.format = "ugs-map";
      break;
    case MapSourceKind::kSplatFile: {
      SplatFormat format = SplatFormat::kInriaPly;
      map.model = ReadSplatFile(path, &format);
      found.format = SplatFormatName(format);
      map.provenance.source = path;
      map.provenance.source_format = found.format;
      break;
    }
    case MapSourceKind::kScaffoldCheckpoint: {
      ScaffoldCheckpointOptions checkpoint_options;
      checkpoint_options.iteration = options.scaffold_iteration;
      ScaffoldCheckpointInfo info;
      map.model = ReadScaffoldCheckpoint(path, checkpoint_options, &info);
      found.format = "scaffold-gs";
      found.scaffold_iteration = info.iteration;
      map.provenance.source =
          (std::filesystem::path(path) / "point_cloud" / ("iteration_" + std::to_string(info.iteration))).string();
      map.provenance.source_format = found.format;
      break;
    }
  }
  if (source) *source = found;
  return map;
}

}  // namespace ugs
