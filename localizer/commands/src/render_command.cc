#include "ugs/commands/render_command.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <sstream>
#include <stdexcept>

#include "ugs/formats/camera_set.h"
#include "ugs/formats/map_source.h"
#include "ugs/render/render_output.h"
#include "ugs/render/uncertainty_render.h"
#include "ugs/render/view_gaussians.h"

namespace ugs {
namespace {

std::string DistortionNote(const std::string& camera_path, const Distortion& d) {
  std::ostringstream out;
  out << camera_path << ": has " << DistortionModelName(d.model) << " distortion (k1 " << d.k1 << ", k2 " << d.k2;
  if (d.IsFisheye()) {
    out << ", k3 " << d.k3 << ", k4 " << d.k4;
  } else {
    out << ", p1 " << d.p1 << ", p2 " << d.p2 << ", k3 " << d.k3;
    if (d.IsRational()) out << ", k4 " << d.k4 << ", k5 " << d.k5 << ", k6 " << d.k6;
  }
  out << "); rendering the undistorted pinhole camera (same fx, fy, cx, cy)";
  return out.str();
}


}  // namespace

std::array<float, 3> ParseBackground(const std::string& text) {
  std::array<float, 3> rgb{};
  std::size_t start = 0;
  for (int c = 0; c < 3; ++c) {
    const std::size_t comma = text.find(',', start);
    const bool last = c == 2;
    if (last != (comma == std::string::npos))
      throw std::invalid_argument("--background \"" + text + "\": expected three numbers r,g,b");
    const std::string token = text.substr(start, last ? std::string::npos : comma - start);
    char* end = nullptr;
    const double value = std::strtod(token.c_str(), &end);
    if (token.empty() || end != token.c_str() + token.size() || !std::isfinite(value) || value < 0 || value > 1)
      throw std::invalid_argument("--background \"" + text + "\": \"" + token + "\" is not a number in [0, 1]");
    rgb[c] = float(value);
    start = comma + 1;
  }
  return rgb;
}

std::string RenderCommandOptions::Validate() const {
  if (map_path.empty()) return "--map is empty.";
  if (camera_path.empty()) return "--camera is empty.";
  if (output_path.empty()) return "--out is empty.";
  try {
    RenderFileKindFromPath(output_path);
    ParseBackground(background);
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  if (sh_degree < -1 || sh_degree > 3) return "--sh-degree must be in [-1, 3] (is " + std::to_string(sh_degree) + ").";
  if (!std::isfinite(near_plane) || near_plane <= 0) {
    std::ostringstream out;
    out << "--near must be > 0 (is " << near_plane << ").";
    return out.str();
  }
  if (num_threads < 0) return "--threads must be >= 0 (is " + std::to_string(num_threads) + ").";
  if (scaffold_iteration < -1)
    return "--iteration must be an iteration number, or -1 for the highest (is " +
           std::to_string(scaffold_iteration) + ").";
  if (uncertainty_composite != "paper" && uncertainty_composite != "released")
    return "--uncertainty must be paper or released (is " + uncertainty_composite + ").";
  return "";
}

RenderOptions ToRenderOptions(const RenderCommandOptions& options) {
  RenderOptions render;
  render.near_plane = options.near_plane;
  render.sh_degree = options.sh_degree;
  render.num_threads = options.num_threads;
  const std::array<float, 3> background = ParseBackground(options.background);
  std::copy(background.begin(), background.end(), render.background);
  return render;
}

RenderCommandReport RunRenderCommand(const RenderCommandOptions& options) {
  if (const std::string error = options.Validate(); !error.empty()) throw std::invalid_argument(error);
  RenderCommandReport report;

  // The camera first: it is small, so a typo in it fails before a large map
  // is read.
  const CameraJson camera_json = ReadCameraJson(options.camera_path);
  PinholeCamera camera = camera_json.camera;
  if (!camera.distortion.IsZero()) {
    report.notes.push_back(DistortionNote(options.camera_path, camera.distortion));
    camera = camera.WithoutDistortion();
  }

  MapSourceOptions source_options;
  source_options.scaffold_iteration = options.scaffold_iteration;
  MapSource source;
  const UncertaintyMap map = ReadMapSource(options.map_path, source_options, &source);
  if (options.colormap && map.uncertainty.empty())
    throw std::invalid_argument(options.map_path +
                                ": --colormap needs a baked map (ugs-map bake); this map has no uncertainty");
  report.map_format = source.format;
  report.model = SplatModelKindName(KindOf(map.model));
  report.width = camera.width;
  report.height = camera.height;

  RenderResult render;
  MapRenderer renderer;
  std::vector<float> uncertainty;
  const RenderOptions render_options = ToRenderOptions(options);
  if (map.uncertainty.empty()) {
    renderer.Render(map.model, camera, camera_json.cam_from_world, render_options, &render, &report.summary);
  } else {
    renderer.RenderWithUncertainty(map.model, map.uncertainty, camera, camera_json.cam_from_world, render_options,
                                   ParseUncertaintyComposite(options.uncertainty_composite), &render, &uncertainty,
                                   &report.summary);
    // The depth-weighted composite served U; the file holds U itself.
    render.num_extra = 0;
    render.extra.clear();
  }
  const GaussianCloud& rendered = renderer.view().cloud();
  report.num_gaussians = rendered.size();
  report.sh_degree = rendered.sh_degree;
  if (const auto* scaffold = std::get_if<ScaffoldGsModel>(&map.model)) {
    report.num_anchors = scaffold->num_anchors();
    report.num_visible_anchors = renderer.view().decode_summary().num_visible_anchors;
    report.decode_ms = renderer.view().decode_summary().total_ms;
  }
  WriteRenderResult(options.output_path, render, uncertainty.empty() ? nullptr : &uncertainty);
  if (options.colormap) {
    report.colormap_path = ColormapPath(options.output_path);
    WritePng(report.colormap_path, UncertaintyColormap(uncertainty, render));
  }
  return report;
}

std::string DescribeRenderReport(const RenderCommandOptions& options, const RenderCommandReport& report) {
  char line[512];
  if (report.model == SplatModelKindName(SplatModelKind::kScaffoldGs)) {
    std::snprintf(line, sizeof(line),
                  "rendered %dx%d from %zu neural Gaussians decoded from %zu of %zu anchors (%s) in %.1f ms "
                  "(decode %.1f ms), %zu visible -> %s",
                  report.width, report.height, report.num_gaussians, report.num_visible_anchors, report.num_anchors,
                  report.map_format.c_str(), report.summary.total_ms + report.decode_ms, report.decode_ms,
                  report.summary.num_visible, options.output_path.c_str());
  } else {
    std::snprintf(line, sizeof(line), "rendered %dx%d from %zu Gaussians (%s, SH degree %d) in %.1f ms, %zu visible -> %s",
                  report.width, report.height, report.num_gaussians, report.map_format.c_str(), report.sh_degree,
                  report.summary.total_ms, report.summary.num_visible, options.output_path.c_str());
  }
  std::string text = line;
  if (!report.colormap_path.empty()) text += " (uncertainty colour map -> " + report.colormap_path + ")";
  return text;
}

}  // namespace ugs
