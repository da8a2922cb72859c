// The `render` subcommand that both programs offer (ugs-map render and
// ugs-loc render share this one implementation, so the contract in
// docs/cli.md has one home). An app library: the render library itself knows
// nothing of command lines or of which map files exist.
#pragma once

#include <array>
#include <cstddef>
#include <string>
#include <vector>

#include "ugs/render/rasterizer.h"

namespace ugs {

// The `render` subcommand's options.
struct RenderCommandOptions {
  std::string map_path;     // a map file, splat file or Scaffold-GS folder (ugs/formats/map_source.h)
  int scaffold_iteration = -1;  // Scaffold-GS folders: point_cloud/iteration_N; -1: the highest
  std::string camera_path;  // CAMERA.json (docs/conventions.md)
  std::string output_path;  // .png or .exr
  int sh_degree = -1;       // -1: the map's
  double near_plane = 0.01;
  std::string background = "0,0,0";  // r,g,b in [0, 1]
  int num_threads = 0;               // 0: TBB's default
  // Baked maps only: how U is composited ("paper" or "released"), and
  // whether to write its false-colour PNG beside the output.
  std::string uncertainty_composite = "paper";
  bool colormap = false;

  // Empty when valid; otherwise a sentence naming the option and value.
  std::string Validate() const;
};

// "r,g,b" with three numbers in [0, 1]. Throws std::invalid_argument quoting
// the text.
std::array<float, 3> ParseBackground(const std::string& text);

// The renderer's options for a (valid) command.
RenderOptions ToRenderOptions(const RenderCommandOptions& options);

// Declares the options on a CLI11 (sub)command. A template so that the
// renderer library does not depend on CLI11: App is CLI::App.
template <class App>
void AddRenderCommandOptions(App* command, RenderCommandOptions* options) {
  command->add_option("--map", options->map_path,
                      "Map: map file (.vdb), splat file (INRIA PLY, compressed PLY, .spz) or Scaffold-GS output folder")
      ->required();
  command->add_option("--iteration", options->scaffold_iteration,
                      "Scaffold-GS folders: read point_cloud/iteration_N (default: the highest)");
  command->add_option("--camera", options->camera_path, "CAMERA.json with intrinsics and cam_from_world")
      ->required();
  command->add_option("--out", options->output_path, "Output: .png (RGB) or .exr (float channels)")->required();
  command->add_option("--sh-degree", options->sh_degree, "SH degree used, clamped to the map's (-1: the map's)");
  command->add_option("--near", options->near_plane, "Near plane: Gaussians at view depth <= this are culled");
  command->add_option("--background", options->background, "Background colour r,g,b in [0, 1]");
  command->add_option("--threads", options->num_threads, "Renderer threads (0: all cores)");
  command->add_option("--uncertainty", options->uncertainty_composite,
                      "Baked maps: U compositing, paper (Eq. 7) or released (the released code's log rule)");
  command->add_flag("--colormap", options->colormap,
                    "Baked maps: also write a false-colour PNG of U beside the output (OUT_uncertainty.png)");
}

struct RenderCommandReport {
  std::string map_format;  // MapSource::format: "ugs-map", a SplatFormatName, or "scaffold-gs"
  std::string model;       // SplatModelKindName: "gaussians" or "scaffold-gs"
  std::size_t num_gaussians = 0;  // rendered: for Scaffold-GS, the neural Gaussians decoded for the view
  std::size_t num_anchors = 0;    // Scaffold-GS: all anchors, and those the prefilter passed
  std::size_t num_visible_anchors = 0;
  double decode_ms = 0;
  int sh_degree = 0;
  int width = 0, height = 0;
  RenderSummary summary;
  std::string colormap_path;  // written only with --colormap
  // Things the user should know, one line each (e.g. distortion ignored).
  std::vector<std::string> notes;
};

// Validates, reads the camera and the map, renders and writes the file.
// Throws std::invalid_argument (bad options), ugs::FormatError (unreadable
// input, naming the file) or std::runtime_error (cannot write).
RenderCommandReport RunRenderCommand(const RenderCommandOptions& options);

// One line for people: size, count, time, output.
std::string DescribeRenderReport(const RenderCommandOptions& options, const RenderCommandReport& report);

}  // namespace ugs
