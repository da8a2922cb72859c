// `ugs-map distill` (scaffold_distill.h): read, distill, write.
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <stdexcept>
#include <variant>

#include "ugs/formats/camera_set.h"
#include "ugs/formats/map_file.h"
#include "ugs/formats/map_source.h"
#include "ugs/mapper/import.h"
#include "ugs/mapper/scaffold_distill.h"

namespace ugs {
namespace {

double SecondsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

}  // namespace

std::string DistillCommandOptions::Validate() const {
  if (map_path.empty()) return "--map is required";
  if (cameras_path.empty()) return "--cameras is required";
  if (output_path.empty()) return "--out is required";
  std::error_code error;
  if (std::filesystem::equivalent(map_path, output_path, error)) return "--out " + output_path + " is the map itself";
  if (std::string e = distill.Validate(); !e.empty()) return e;
  return "";
}

DistillCommandReport RunDistillCommand(const DistillCommandOptions& options) {
  if (std::string error = options.Validate(); !error.empty()) throw std::invalid_argument(error);
  DistillCommandReport report;
  auto start = std::chrono::steady_clock::now();
  MapSource source;
  const UncertaintyMap input = ReadMapSource(options.map_path, {}, &source);
  const GaussianCloud* target = std::get_if<GaussianCloud>(&input.model);
  if (!target)
    throw std::invalid_argument(options.map_path + " holds " + DescribeSplatModel(input.model) +
                                ", not explicit Gaussians: distill fits a Scaffold-GS model to an explicit map");
  const CameraSet cameras = ReadCameraSet(options.cameras_path);
  report.source_format = source.format;
  report.read_seconds = SecondsSince(start);

  UncertaintyMap map;
  map.model = DistillScaffold(*target, cameras.images, options.distill, &report.distill);
  map.provenance.source = options.map_path;
  map.provenance.source_format = source.format;
  map.provenance.cameras = options.cameras_path;
  const MapWriteFigures written = StampAndWriteMapFile(options.output_path, "ugs-map distill", &map);
  report.write_seconds = written.seconds;
  report.file_bytes = written.file_bytes;
  return report;
}

std::string DescribeScaffoldDistillReport(const ScaffoldDistillReport& r) {
  char text[1024];
  std::snprintf(text, sizeof(text),
                "%zu anchors from %zu Gaussians (%.2f per anchor, voxel %.4g, %zu voxels split, %zu means not "
                "bit-exact, largest error %.2g); %d iterations in %.1f s (final loss %.4g); at %d views: opacity MAE %.4f, log-scale "
                "RMSE %.4f, rotation median %.2f deg p90 %.2f deg, colour RMSE %.4f, %zu of %zu members masked, "
                "%zu spare slots shown; PSNR vs the target %.2f dB mean (%.2f..%.2f); %.1f s in all",
                r.num_anchors, r.num_target_gaussians, r.mean_members, r.voxel_size, r.num_split_voxels,
                r.means_not_exact, r.max_mean_error, r.iterations, r.fit_seconds, r.final_loss, r.renders.num_views, r.opacity_mae,
                r.log_scale_rmse, r.rotation_median_deg, r.rotation_p90_deg, r.colour_rmse, r.members_masked,
                r.evaluated_members, r.spare_slots_kept, r.renders.psnr_mean, r.renders.psnr_min,
                r.renders.psnr_max, r.total_seconds);
  return text;
}

std::string DescribeDistillCommandReport(const DistillCommandOptions& options, const DistillCommandReport& report) {
  char prefix[512];
  std::snprintf(prefix, sizeof(prefix), "distilled %s (%s) -> %s (%.2f MB): ", options.map_path.c_str(),
                report.source_format.c_str(), options.output_path.c_str(), report.file_bytes / 1e6);
  return prefix + DescribeScaffoldDistillReport(report.distill);
}

}  // namespace ugs
