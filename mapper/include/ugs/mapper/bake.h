// `ugs-map bake`: Fisher information of a map over a camera set, reduced to
// one uncertainty value per element (Gaussian, or Scaffold-GS neural
// Gaussian) and written as the baked map file the runtime loads
// (formats/map_file.h; docs/uncertainty.md says what is baked).
#pragma once

#include <functional>
#include <utility>
#include <string>
#include <vector>

#include "ugs/formats/gaussians.h"
#include "ugs/gradients/fisher.h"
#include "ugs/gradients/scaffold_fisher.h"
#include "ugs/mapper/retrieval_bake.h"

namespace ugs {

struct BakeOptions {
  std::string map_path;      // any map source (ugs/formats/map_source.h)
  int scaffold_iteration = -1;  // Scaffold-GS folders: point_cloud/iteration_N; -1: the highest
  std::string cameras_path;  // transforms.json or COLMAP model
  // Optional split.json (ugs/formats/split.h): bake over its "train" list
  // only, the views the map was trained on.
  std::string split_path;
  std::string output_path;   // the map file (.vdb)
  // Optional --export-fisher: explicit maps write this CSV; Scaffold-GS maps
  // write two beside it (ScaffoldFisherCsvPaths).
  std::string fisher_csv_path;
  // Parameter groups whose Fisher diagonal enters the uncertainty. Explicit
  // maps: mean, log_scale, rotation, opacity, colour; Scaffold-GS maps:
  // offset, feature. Empty: the model's default, geometry for explicit maps
  // (mean: the PnP needs to know where depth is unreliable) and the paper's
  // parameters for Scaffold-GS (offset,feature).
  std::vector<std::string> parameter_groups;
  double lambda = 1e-6;     // variance = 1 / (information + lambda), FisherRF's damping
  std::string output = "rgb";  // rgb | depth | rgb+depth: what the likelihood is on
  int width = 256;          // Fisher renders at this width (cameras scaled); 0: the cameras' own
  int num_threads = 0;      // 0: TBB's default
  double voxel_size = 0;    // of the uncertainty field; 0: automatic
  // The retrieval index of the views, for localization without a prior
  // (source "none": no index).
  RetrievalBakeOptions retrieval;

  // Empty when valid; otherwise a sentence naming the option and value.
  std::string Validate() const;
};

struct BakeReport {
  std::string model;               // SplatModelKindName
  std::size_t num_gaussians = 0;   // elements baked: Gaussians, or neural Gaussians
  std::size_t num_anchors = 0;     // Scaffold-GS
  double kept_fraction = -1;       // Scaffold-GS: mean over the views
  std::vector<std::string> parameter_groups;  // the groups used
  std::vector<std::string> fisher_csv_paths;  // written
  int num_views = 0;
  int fisher_width = 0, fisher_height = 0;
  double fisher_seconds = 0, write_seconds = 0;
  double uncertainty_p5 = 0, uncertainty_p50 = 0, uncertainty_p95 = 0;  // of the constrained elements
  // Elements no view constrains (never blended into a pixel: for Scaffold-GS,
  // neural Gaussians no view keeps); they never render either. The
  // percentiles above are over the others.
  std::size_t num_unconstrained = 0;
  std::size_t file_bytes = 0;
  // The retrieval index: "photos", "renders" or "none"; its views, size and
  // build time.
  std::string retrieval_source = "none";
  std::size_t retrieval_views = 0, retrieval_bytes = 0;
  double retrieval_seconds = 0;
  std::string retrieval_skipped;  // why source auto built none (too few features)
};

// u_i = sum over the chosen parameters k of 1 / (H_ik + lambda): the trace of
// the damped inverse diagonal Fisher, a variance (docs/uncertainty.md).
// information_i = sum_k H_ik. Column indices from fisher.parameter_names.
void ReduceFisher(const FisherDiagonal& fisher, const std::vector<std::string>& parameter_groups, double lambda,
                  std::vector<float>* uncertainty, std::vector<float>* information);

// The Scaffold-GS counterpart: u_e = sum over the groups of 1 / (H + lambda)
// over the parameters neural Gaussian e = a * k + j is a function of: its
// offset's 3 ("offset") and its anchor's F features ("feature", shared by
// the anchor's k Gaussians); information_e = the sum of those H. Throws
// std::invalid_argument naming an unknown group.
void ReduceScaffoldFisher(const ScaffoldFisherDiagonal& fisher, const std::vector<std::string>& parameter_groups,
                          double lambda, std::vector<float>* uncertainty, std::vector<float>* information);

// Where --export-fisher F.csv puts a Scaffold-GS map's two files:
// F_offsets.csv and F_features.csv.
std::pair<std::string, std::string> ScaffoldFisherCsvPaths(const std::string& path);

// "rgb" | "depth" | "rgb+depth" (BakeOptions::output). Throws
// std::invalid_argument naming the value otherwise.
FisherOutput ParseFisherOutput(const std::string& name);

// The views as the bake differentiates them: undistorted, and scaled to
// `width` where they are wider (0: as they are).
std::vector<PosedImage> FisherViews(const std::vector<PosedImage>& views, int width);

// Parameter names of an explicit map's group ("mean" -> mean_x mean_y
// mean_z, ...). Throws std::invalid_argument naming an unknown group.
std::vector<std::string> ParameterGroupNames(const std::string& group);

// Runs the bake; progress(done, total) after each view. Throws
// std::invalid_argument (options), FormatError (inputs) or std::runtime_error.
BakeReport Bake(const BakeOptions& options, const std::function<void(int, int)>& progress = {});

std::string DescribeBakeReport(const BakeOptions& options, const BakeReport& report);

}  // namespace ugs
