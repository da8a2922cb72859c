// `ugs-map export`: a map as a standard INRIA 3DGS PLY that common splat
// viewers open. A Scaffold-GS map has no Gaussians of its own, only anchors
// that decode per view, so it is exported
// - at one view (--camera): the neural Gaussians decoded there, as they are
//   rendered from it (colours exact there, SH degree 0); or
// - merged over several views (--cameras): every neural Gaussian kept in at
//   least one view, with its opacity averaged over the views that see its
//   anchor (0 where it was masked out), its log-scales and its
//   (sign-aligned) rotation averaged over the views that keep it, and its
//   colour fitted as spherical harmonics of degree --sh-degree by least
//   squares to the decoded colours of those views (as a function of the
//   viewing direction, the way 3DGS evaluates SH).
// An explicit map is written as it is (a format conversion).
// --color-by uncertainty colours every exported Gaussian by its baked
// uncertainty instead (ugs/mapper/uncertainty_colours.h; SH degree 0, so
// viewers show the colour from every side), the scale written beside.
#pragma once

#include <cstddef>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "ugs/formats/gaussians.h"
#include "ugs/formats/camera_set.h"
#include "ugs/formats/scaffold_gs.h"
#include "ugs/mapper/uncertainty_colours.h"
#include "ugs/render/scaffold_decoder.h"

namespace ugs {

struct ExportOptions {
  std::string map_path;         // any map source (ugs/formats/map_source.h)
  int scaffold_iteration = -1;  // Scaffold-GS folders: point_cloud/iteration_N; -1: the highest
  std::string output_path;      // .ply
  std::string camera_path;      // Scaffold-GS: decode at this view (CAMERA.json)
  std::string cameras_path;     // Scaffold-GS: merge over these views (transforms.json or COLMAP)
  int sh_degree = 0;            // merged exports: the SH degree fitted (0..3)
  double near_plane = 0.01;     // the decoder's prefilter (the renderer's default)
  int num_threads = 0;          // 0: TBB's default
  // "map": the map's own colours; "uncertainty": the baked uncertainty's
  // (a baked map only).
  std::string color_by = "map";
  UncertaintyColourOptions colours;

  // Empty when valid; otherwise a sentence naming the option and value.
  std::string Validate() const;
};

struct ExportReport {
  std::string model;            // SplatModelKindName
  int num_views = 0;            // decoded
  std::size_t num_gaussians = 0;  // written
  std::size_t num_elements = 0;   // the map's (Gaussians, or anchors x offsets)
  int sh_degree = 0;
  // Merged exports: mean views keeping an exported Gaussian, and the RMS
  // residual of the SH fit over every (view, Gaussian) colour sample.
  double mean_views_per_gaussian = 0;
  double colour_fit_rms = 0;
  double seconds = 0;
  std::size_t file_bytes = 0;
  std::vector<std::string> notes;
  std::optional<UncertaintyColourScale> colour_scale;  // --color-by uncertainty
};

// The merge over views of a Scaffold-GS model (the --cameras export),
// undistorted views as given. progress(done, total) after each view.
struct MergedScaffoldExport {
  GaussianCloud cloud;
  std::vector<uint32_t> element_index;  // per exported Gaussian: a * k + j
  double mean_views_per_gaussian = 0;
  double colour_fit_rms = 0;
};
MergedScaffoldExport MergeScaffoldViews(const ScaffoldGsModel& model, const std::vector<PosedImage>& views,
                                        int sh_degree, const ScaffoldDecodeOptions& decode,
                                        const std::function<void(int, int)>& progress = {});

// Throws std::invalid_argument (options) or FormatError (inputs).
ExportReport Export(const ExportOptions& options, const std::function<void(int, int)>& progress = {});

std::string DescribeExportReport(const ExportOptions& options, const ExportReport& report);

}  // namespace ugs
