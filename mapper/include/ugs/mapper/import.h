// `ugs-map import`: any map source (ugs/formats/map_source.h: splat files,
// Scaffold-GS folders, map files of this or an older version) written as the
// project's map file, with its provenance, so that the runtime loads one file
// whatever the map was made with. Nothing is baked: a map without
// uncertainty localizes as a flat map until `ugs-map bake`.
#pragma once

#include <cstddef>
#include <string>

#include "ugs/formats/map_file.h"

namespace ugs {

struct ImportOptions {
  std::string source_path;
  std::string output_path;      // the map file (.vdb)
  int scaffold_iteration = -1;  // Scaffold-GS folders: point_cloud/iteration_N; -1: the highest

  // Empty when valid; otherwise a sentence naming the option and value.
  std::string Validate() const;
};

struct ImportReport {
  std::string source_format;  // MapSource::format
  std::string model;          // SplatModelKindName
  std::string description;    // DescribeSplatModel
  int scaffold_iteration = 0;
  bool has_uncertainty = false;  // a baked map file keeps its uncertainty
  double read_seconds = 0, write_seconds = 0;
  std::size_t source_bytes = 0, file_bytes = 0;
};

// Throws std::invalid_argument (options) or FormatError (input, output).
ImportReport Import(const ImportOptions& options);

std::string DescribeImportReport(const ImportOptions& options, const ImportReport& report);

// What writing a map file took: every ugs-map command that writes one
// reports it.
struct MapWriteFigures {
  double seconds = 0;
  std::size_t file_bytes = 0;
};

// Stamps map's provenance with created_by and ProvenanceTimestamp(), writes
// it (ugs::WriteMapFile) and measures the write. Throws as WriteMapFile.
MapWriteFigures StampAndWriteMapFile(const std::string& path, const std::string& created_by, UncertaintyMap* map);

// ISO 8601 UTC, for map provenance; SOURCE_DATE_EPOCH (the
// reproducible-builds convention) fixes it so that the same inputs give
// byte-identical map files.
std::string ProvenanceTimestamp();

}  // namespace ugs
