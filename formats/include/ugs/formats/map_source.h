// Every input a map can come from, read into one UncertaintyMap: the
// project's map file (with its uncertainty when baked), a splat file (INRIA /
// gsplat PLY, PlayCanvas compressed PLY, Niantic .spz) or a Scaffold-GS
// output folder (cfg_args, point_cloud/iteration_N/ with its MLPs). What
// renders, bakes, imports, inspects or localizes a map reads it here, so
// every command takes every kind.
#pragma once

#include <string>

#include "ugs/formats/map_file.h"

namespace ugs {

enum class MapSourceKind { kMapFile, kSplatFile, kScaffoldCheckpoint };

struct MapSourceOptions {
  // Scaffold-GS folders: point_cloud/iteration_N to read; -1: the highest N.
  int scaffold_iteration = -1;
};

struct MapSource {
  MapSourceKind kind = MapSourceKind::kMapFile;
  // "ugs-map", a SplatFormatName ("3dgs-ply", ...), or "scaffold-gs".
  std::string format;
  int scaffold_iteration = 0;  // the iteration read (Scaffold-GS folders)
};

// A folder is a Scaffold-GS checkpoint, a file starting with the OpenVDB magic
// a map file, any other file a splat file. Throws FormatError naming path
// when it does not exist or is a folder that is not a checkpoint.
MapSourceKind DetectMapSource(const std::string& path);

// Reads path, whatever it holds. Splat files and checkpoints give a map
// without uncertainty whose provenance names the source (for a checkpoint,
// its iteration folder). Throws FormatError naming the file and field.
UncertaintyMap ReadMapSource(const std::string& path, const MapSourceOptions& options = {},
                             MapSource* source = nullptr);

}  // namespace ugs
