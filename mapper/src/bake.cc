#include "ugs/mapper/bake.h"

#include "ugs/formats/split.h"
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdint>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <stdexcept>

#include "ugs/formats/camera_set.h"
#include "ugs/formats/map_file.h"
#include "ugs/formats/map_source.h"
#include "ugs/mapper/import.h"
#include "ugs/mapper/inspect.h"
#include "ugs/render/view_gaussians.h"

namespace ugs {
namespace {

std::string Join(const std::vector<std::string>& parts) {
  std::string out;
  for (const std::string& part : parts) out += (out.empty() ? "" : ",") + part;
  return out;
}

}  // namespace

FisherOutput ParseFisherOutput(const std::string& name) {
  if (name == "rgb") return FisherOutput::kRgb;
  if (name == "depth") return FisherOutput::kDepth;
  if (name == "rgb+depth") return FisherOutput::kRgbAndDepth;
  throw std::invalid_argument("--output must be rgb, depth or rgb+depth, got \"" + name + "\"");
}

std::vector<PosedImage> FisherViews(const std::vector<PosedImage>& input, int width) {
  std::vector<PosedImage> views = input;
  for (PosedImage& view : views) {
    view.camera = view.camera.WithoutDistortion();
    if (width > 0 && width < view.camera.width) view.camera = view.camera.Scaled(width);
  }
  return views;
}

std::vector<std::string> ParameterGroupNames(const std::string& group) {
  if (group == "mean") return {"mean_x", "mean_y", "mean_z"};
  if (group == "log_scale") return {"log_scale_0", "log_scale_1", "log_scale_2"};
  if (group == "rotation") return {"rot_w", "rot_x", "rot_y", "rot_z"};
  if (group == "opacity") return {"opacity_logit"};
  if (group == "colour") return {"f_dc_0", "f_dc_1", "f_dc_2"};
  throw std::invalid_argument("unknown parameter group \"" + group +
                              "\" (use mean, log_scale, rotation, opacity, colour; Scaffold-GS maps: offset, feature)");
}

namespace {

constexpr const char* kScaffoldGroups[] = {"offset", "feature"};

bool IsScaffoldGroup(const std::string& group) {
  return std::find(std::begin(kScaffoldGroups), std::end(kScaffoldGroups), group) != std::end(kScaffoldGroups);
}

// The groups a bake of this model uses; throws std::invalid_argument naming a
// group the model does not have.
std::vector<std::string> GroupsFor(SplatModelKind kind, const std::vector<std::string>& requested) {
  const bool scaffold = kind == SplatModelKind::kScaffoldGs;
  if (requested.empty()) return scaffold ? std::vector<std::string>{"offset", "feature"} : std::vector<std::string>{"mean"};
  for (const std::string& group : requested) {
    if (scaffold && !IsScaffoldGroup(group))
      throw std::invalid_argument("--params: \"" + group + "\" is not a parameter group of a Scaffold-GS map (use offset, feature)");
    if (!scaffold && IsScaffoldGroup(group))
      throw std::invalid_argument("--params: \"" + group +
                                  "\" is a Scaffold-GS group; this map holds explicit Gaussians (use mean, log_scale, "
                                  "rotation, opacity, colour)");
  }
  return requested;
}

}  // namespace

std::string BakeOptions::Validate() const {
  if (map_path.empty()) return "--map is required";
  if (cameras_path.empty()) return "--cameras is required";
  if (output_path.empty()) return "--out is required";
  if (scaffold_iteration < -1) return "--iteration must be an iteration number, got " + std::to_string(scaffold_iteration);
  try {
    for (const std::string& group : parameter_groups)
      if (!IsScaffoldGroup(group)) ParameterGroupNames(group);
    ParseFisherOutput(output);
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  if (!(lambda > 0.0) || !std::isfinite(lambda)) return "--lambda must be positive, got " + std::to_string(lambda);
  // Fisher renders are width x (its height) floats per channel and thread:
  // a typo must not ask for gigabytes.
  if (width < 0 || width > 16384) return "--width must be in [0, 16384] (0: the cameras' own), got " + std::to_string(width);
  if (num_threads < 0) return "--threads must be >= 0, got " + std::to_string(num_threads);
  if (!(voxel_size >= 0.0)) return "--voxel-size must be >= 0, got " + std::to_string(voxel_size);
  if (std::string e = retrieval.Validate(); !e.empty()) return e;
  return "";
}

void ReduceFisher(const FisherDiagonal& fisher, const std::vector<std::string>& parameter_groups, double lambda,
                  std::vector<float>* uncertainty, std::vector<float>* information) {
  std::vector<int> columns;
  for (const std::string& group : parameter_groups) {
    for (const std::string& name : ParameterGroupNames(group)) {
      const auto it = std::find(fisher.parameter_names.begin(), fisher.parameter_names.end(), name);
      if (it == fisher.parameter_names.end()) throw std::invalid_argument("Fisher diagonal lacks " + name);
      columns.push_back(static_cast<int>(it - fisher.parameter_names.begin()));
    }
  }
  uncertainty->assign(fisher.num_gaussians, 0.0f);
  information->assign(fisher.num_gaussians, 0.0f);
  for (std::size_t i = 0; i < fisher.num_gaussians; ++i) {
    double variance = 0.0, info = 0.0;
    for (int k : columns) {
      variance += 1.0 / (fisher.at(i, k) + lambda);
      info += fisher.at(i, k);
    }
    (*uncertainty)[i] = static_cast<float>(variance);
    (*information)[i] = static_cast<float>(info);
  }
}

void ReduceScaffoldFisher(const ScaffoldFisherDiagonal& fisher, const std::vector<std::string>& parameter_groups,
                          double lambda, std::vector<float>* uncertainty, std::vector<float>* information) {
  bool use_offset = false, use_feature = false;
  for (const std::string& group : parameter_groups) {
    if (group == "offset") use_offset = true;
    else if (group == "feature") use_feature = true;
    else throw std::invalid_argument("unknown Scaffold-GS parameter group \"" + group + "\" (use offset, feature)");
  }
  const std::size_t k = fisher.n_offsets, f = fisher.feat_dim;
  uncertainty->assign(fisher.num_anchors * k, 0.0f);
  information->assign(fisher.num_anchors * k, 0.0f);
  for (std::size_t a = 0; a < fisher.num_anchors; ++a) {
    // The anchor's share: the same for its k Gaussians.
    double feature_variance = 0, feature_info = 0;
    if (use_feature) {
      for (std::size_t i = 0; i < f; ++i) {
        feature_variance += 1.0 / (fisher.features[a * f + i] + lambda);
        feature_info += fisher.features[a * f + i];
      }
    }
    for (std::size_t j = 0; j < k; ++j) {
      double variance = feature_variance, info = feature_info;
      if (use_offset) {
        for (int c = 0; c < 3; ++c) {
          const double h = fisher.offsets[(a * k + j) * 3 + c];
          variance += 1.0 / (h + lambda);
          info += h;
        }
      }
      (*uncertainty)[a * k + j] = static_cast<float>(variance);
      (*information)[a * k + j] = static_cast<float>(info);
    }
  }
}

std::pair<std::string, std::string> ScaffoldFisherCsvPaths(const std::string& path) {
  const std::filesystem::path p(path);
  const std::string stem = (p.parent_path() / p.stem()).string();
  const std::string extension = p.has_extension() ? p.extension().string() : ".csv";
  return {stem + "_offsets" + extension, stem + "_features" + extension};
}

namespace {

// The explicit map's information and its reduction.
// seen[i]: element i was blended into some pixel of some view.
void BakeGaussians(const BakeOptions& options, const GaussianCloud& cloud, const std::vector<PosedImage>& views,
                   const std::function<void(int, int)>& progress, UncertaintyMap* map, BakeReport* report,
                   std::vector<uint8_t>* seen) {
  FisherOptions fisher_options;
  fisher_options.output = ParseFisherOutput(options.output);
  fisher_options.render.num_threads = options.num_threads;
  const FisherDiagonal fisher = AccumulateFisher(cloud, views, fisher_options, progress);
  if (!options.fisher_csv_path.empty()) {
    WriteFisherCsv(options.fisher_csv_path, fisher);
    report->fisher_csv_paths = {options.fisher_csv_path};
  }
  ReduceFisher(fisher, report->parameter_groups, options.lambda, &map->uncertainty, &map->information);
  seen->assign(fisher.num_gaussians, 0);
  for (std::size_t i = 0; i < fisher.num_gaussians; ++i)
    for (int k = 0; k < fisher.params_per_gaussian; ++k) (*seen)[i] |= fisher.at(i, k) > 0;
}

// seen[e]: neural Gaussian e was blended into some pixel of some view (its
// offset has information; its anchor's feature may have some regardless).
void BakeScaffold(const BakeOptions& options, const ScaffoldGsModel& model, const std::vector<PosedImage>& views,
                  const std::function<void(int, int)>& progress, UncertaintyMap* map, BakeReport* report,
                  std::vector<uint8_t>* seen) {
  ScaffoldFisherOptions fisher_options;
  fisher_options.output = ParseFisherOutput(options.output);
  fisher_options.render.num_threads = options.num_threads;
  fisher_options.decode = DecodeOptionsFor(fisher_options.render);
  const ScaffoldFisherDiagonal fisher = AccumulateScaffoldFisher(model, views, fisher_options, progress);
  if (!options.fisher_csv_path.empty()) {
    const auto [offsets, features] = ScaffoldFisherCsvPaths(options.fisher_csv_path);
    WriteScaffoldFisherCsv(offsets, features, fisher);
    report->fisher_csv_paths = {offsets, features};
  }
  ReduceScaffoldFisher(fisher, report->parameter_groups, options.lambda, &map->uncertainty, &map->information);
  seen->assign(model.num_neural_gaussians(), 0);
  for (std::size_t e = 0; e < seen->size(); ++e)
    (*seen)[e] = fisher.offsets[3 * e] > 0 || fisher.offsets[3 * e + 1] > 0 || fisher.offsets[3 * e + 2] > 0;
  report->num_anchors = model.num_anchors();
  report->kept_fraction = fisher.mean_kept_fraction;
  map->provenance.kept_fraction = fisher.mean_kept_fraction;
}

}  // namespace

BakeReport Bake(const BakeOptions& options, const std::function<void(int, int)>& progress) {
  if (const std::string error = options.Validate(); !error.empty()) throw std::invalid_argument(error);
  CameraSet cameras = ReadCameraSet(options.cameras_path);
  if (!options.split_path.empty()) cameras = SubsetOf(cameras, ReadSplitJson(options.split_path, cameras).train);
  if (cameras.images.empty())
    throw std::invalid_argument(options.cameras_path + ": the camera set has no views");
  MapSourceOptions source_options;
  source_options.scaffold_iteration = options.scaffold_iteration;
  MapSource source;
  UncertaintyMap map = ReadMapSource(options.map_path, source_options, &source);
  // A map file (say, an import) is baked anew from its Gaussians; the
  // provenance keeps where they first came from.
  const MapProvenance read = map.provenance;
  map.uncertainty.clear();
  map.information.clear();
  map.provenance = {};
  map.provenance.source = read.source.empty() ? options.map_path : read.source;
  map.provenance.source_format = read.source_format.empty() ? source.format : read.source_format;

  BakeReport report;
  const SplatModelKind kind = KindOf(map.model);
  report.model = SplatModelKindName(kind);
  report.parameter_groups = GroupsFor(kind, options.parameter_groups);
  report.num_gaussians = NumElements(map.model);
  report.num_views = static_cast<int>(cameras.images.size());
  const std::vector<PosedImage> views = FisherViews(cameras.images, options.width);
  report.fisher_width = views.front().camera.width;
  report.fisher_height = views.front().camera.height;

  const auto start = std::chrono::steady_clock::now();
  std::vector<uint8_t> seen;
  if (const auto* scaffold = std::get_if<ScaffoldGsModel>(&map.model)) {
    BakeScaffold(options, *scaffold, views, progress, &map, &report, &seen);
  } else {
    BakeGaussians(options, std::get<GaussianCloud>(map.model), views, progress, &map, &report, &seen);
  }
  report.fisher_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::vector<double> values;
  for (std::size_t e = 0; e < seen.size(); ++e) {
    if (seen[e]) values.push_back(map.uncertainty[e]);
    else ++report.num_unconstrained;
  }
  report.uncertainty_p5 = Percentile(values, 5);
  report.uncertainty_p50 = Percentile(values, 50);
  report.uncertainty_p95 = Percentile(values, 95);

  const auto index_start = std::chrono::steady_clock::now();
  try {
    map.retrieval = BuildMapRetrievalIndex(map.model, cameras.images, options.retrieval);
  } catch (const std::invalid_argument& e) {
    // Asked for by default (auto), an index the views cannot give (too few
    // features for the vocabulary) is reported, not a failed bake; asked
    // for by name, it is an error.
    if (options.retrieval.source != "auto") throw;
    report.retrieval_skipped = e.what();
  }
  report.retrieval_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - index_start).count();
  report.retrieval_source = map.retrieval.empty() ? "none" : map.retrieval.source;
  report.retrieval_views = map.retrieval.views.size();
  report.retrieval_bytes = map.retrieval.stored_bytes();

  map.voxel_size = options.voxel_size;
  MapProvenance& provenance = map.provenance;
  provenance.num_views = report.num_views;
  provenance.cameras = options.cameras_path;
  provenance.parameter_set = Join(report.parameter_groups);
  provenance.output = options.output;
  provenance.lambda = options.lambda;
  provenance.uncertainty_definition =
      std::string(kind == SplatModelKind::kScaffoldGs
                      ? "per neural Gaussian, sum over the parameters it is a function of (its offset, its anchor's "
                        "feature) in the parameter set of 1 / (H + lambda)"
                      : "sum over the parameter set of 1 / (H + lambda)") +
      ", H the diagonal Fisher information of the " + options.output + " renders of the views at " +
      std::to_string(report.fisher_width) + " px wide";
  const MapWriteFigures written = StampAndWriteMapFile(options.output_path, "ugs-map bake", &map);
  report.write_seconds = written.seconds;
  report.file_bytes = written.file_bytes;
  return report;
}

std::string DescribeBakeReport(const BakeOptions& options, const BakeReport& report) {
  const bool scaffold = report.model == SplatModelKindName(SplatModelKind::kScaffoldGs);
  char what[160];
  if (scaffold) {
    std::snprintf(what, sizeof(what), "%zu neural Gaussians of %zu Scaffold-GS anchors (params %s; %.0f%% kept per view)",
                  report.num_gaussians, report.num_anchors, Join(report.parameter_groups).c_str(),
                  100 * report.kept_fraction);
  } else {
    std::snprintf(what, sizeof(what), "%zu Gaussians (params %s)", report.num_gaussians,
                  Join(report.parameter_groups).c_str());
  }
  char text[1024];
  std::snprintf(text, sizeof(text),
                "baked %s over %d views (%dx%d, %s) in %.1f s; uncertainty of the constrained ones p5 %.3g, median "
                "%.3g, p95 %.3g; %zu %s unconstrained by any view (never rendered); wrote %s (%.1f MB) in %.2f s",
                what, report.num_views, report.fisher_width, report.fisher_height, options.output.c_str(),
                report.fisher_seconds, report.uncertainty_p5, report.uncertainty_p50, report.uncertainty_p95,
                report.num_unconstrained, scaffold ? "neural Gaussians" : "Gaussians", options.output_path.c_str(),
                report.file_bytes / 1e6, report.write_seconds);
  std::string out = text;
  if (report.retrieval_source == "none") {
    out += "; no retrieval index" + (report.retrieval_skipped.empty() ? "" : " (" + report.retrieval_skipped + ")");
  } else {
    char index[256];
    std::snprintf(index, sizeof(index), "; retrieval index of %zu views (%s, %.0f KB) in %.1f s",
                  report.retrieval_views, report.retrieval_source.c_str(), report.retrieval_bytes / 1024.0,
                  report.retrieval_seconds);
    out += index;
  }
  for (const std::string& csv : report.fisher_csv_paths) out += "; Fisher diagonal -> " + csv;
  return out;
}

}  // namespace ugs
