#include "ugs/mapper/import.h"

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <stdexcept>

#include "ugs/formats/map_source.h"

namespace ugs {
namespace {

double SecondsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// Bytes of a file, or of every file under a folder.
std::size_t BytesOf(const std::string& path) {
  if (!std::filesystem::is_directory(path)) return std::filesystem::file_size(path);
  std::size_t bytes = 0;
  for (const auto& entry : std::filesystem::recursive_directory_iterator(path))
    if (entry.is_regular_file()) bytes += entry.file_size();
  return bytes;
}

}  // namespace

std::string ProvenanceTimestamp() {
  std::time_t now = std::time(nullptr);
  if (const char* epoch = std::getenv("SOURCE_DATE_EPOCH")) now = static_cast<std::time_t>(std::atoll(epoch));
  char text[32];
  std::strftime(text, sizeof(text), "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&now));
  return text;
}

MapWriteFigures StampAndWriteMapFile(const std::string& path, const std::string& created_by, UncertaintyMap* map) {
  map->provenance.created_by = created_by;
  map->provenance.created_at = ProvenanceTimestamp();
  const auto start = std::chrono::steady_clock::now();
  WriteMapFile(path, *map);
  return {SecondsSince(start), static_cast<std::size_t>(std::filesystem::file_size(path))};
}

std::string ImportOptions::Validate() const {
  if (source_path.empty()) return "the source is required";
  if (output_path.empty()) return "--out is required";
  if (scaffold_iteration < -1)
    return "--iteration must be an iteration number, got " + std::to_string(scaffold_iteration);
  std::error_code error;
  if (std::filesystem::equivalent(source_path, output_path, error))
    return "--out " + output_path + " is the source itself";
  return "";
}

ImportReport Import(const ImportOptions& options) {
  if (const std::string error = options.Validate(); !error.empty()) throw std::invalid_argument(error);
  ImportReport report;
  auto start = std::chrono::steady_clock::now();
  MapSourceOptions source_options;
  source_options.scaffold_iteration = options.scaffold_iteration;
  MapSource source;
  UncertaintyMap map = ReadMapSource(options.source_path, source_options, &source);
  report.read_seconds = SecondsSince(start);
  report.source_format = source.format;
  report.model = SplatModelKindName(KindOf(map.model));
  report.description = DescribeSplatModel(map.model);
  report.scaffold_iteration = source.scaffold_iteration;
  report.has_uncertainty = !map.uncertainty.empty();
  report.source_bytes = BytesOf(options.source_path);
  // A map file keeps its provenance (an import of an older version is an
  // upgrade); other sources get theirs now.
  MapWriteFigures written;
  if (source.kind == MapSourceKind::kMapFile) {
    start = std::chrono::steady_clock::now();
    WriteMapFile(options.output_path, map);
    written = {SecondsSince(start), static_cast<std::size_t>(std::filesystem::file_size(options.output_path))};
  } else {
    written = StampAndWriteMapFile(options.output_path, "ugs-map import", &map);
  }
  report.write_seconds = written.seconds;
  report.file_bytes = written.file_bytes;
  return report;
}

std::string DescribeImportReport(const ImportOptions& options, const ImportReport& report) {
  char text[768];
  const std::string iteration =
      report.scaffold_iteration > 0 ? ", iteration " + std::to_string(report.scaffold_iteration) : "";
  std::snprintf(text, sizeof(text), "imported %s (%s%s, %.2f MB, read in %.2f s) -> %s (%.2f MB, written in %.2f s)%s",
                report.description.c_str(), report.source_format.c_str(), iteration.c_str(),
                report.source_bytes / 1e6, report.read_seconds, options.output_path.c_str(),
                report.file_bytes / 1e6, report.write_seconds,
                report.has_uncertainty ? "; its baked uncertainty is kept" : "; not baked (ugs-map bake adds the uncertainty)");
  return text;
}

}  // namespace ugs
