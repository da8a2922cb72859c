// WriteSynthScene: the built-in scene as files (layout in synth_scene.h).
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "ugs/formats/camera_set.h"
#include "ugs/formats/image.h"
#include "ugs/formats/splat_io.h"
#include "ugs/mapper/synth_scene.h"
#include "ugs/render/render_output.h"

namespace ugs {
namespace {

namespace fs = std::filesystem;
using Json = nlohmann::ordered_json;

double SecondsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

Json ToJson(const Eigen::Vector3d& v) { return Json::array({v.x(), v.y(), v.z()}); }

Json BoxJson(const AxisAlignedBox& box) { return Json{{"min", ToJson(box.min)}, {"max", ToJson(box.max)}}; }

Json RegionJson(const SceneRegion& region) {
  return Json{{"name", region.name}, {"description", region.description}, {"box", BoxJson(region.box)}};
}

// Points each view's image_path at its file under folder.
CameraSet WithImagePaths(CameraSet set, const fs::path& folder) {
  for (PosedImage& image : set.images) image.image_path = (folder / image.name).string();
  return set;
}

std::string CameraFileName(int index) {
  char name[32];
  std::snprintf(name, sizeof(name), "cameras/%04d.json", index);
  return name;
}

// How many Gaussians fall in each band of view counts.
Json ViewCountHistogram(const std::vector<int>& view_counts) {
  const std::pair<const char*, int> bands[] = {{"0", 0}, {"1", 1}, {"2", 2}, {"3-9", 3}, {"10-29", 10}, {"30+", 30}};
  std::vector<std::size_t> counts(std::size(bands), 0);
  for (int n : view_counts) {
    std::size_t band = 0;
    while (band + 1 < std::size(bands) && n >= bands[band + 1].second) ++band;
    ++counts[band];
  }
  Json out = Json::object();
  for (std::size_t b = 0; b < std::size(bands); ++b) out[bands[b].first] = counts[b];
  return out;
}

Json SurfaceTable(const SynthScene& scene) {
  std::vector<std::size_t> gaussians(scene.surface_names.size(), 0), seen(scene.surface_names.size(), 0);
  std::vector<double> view_sum(scene.surface_names.size(), 0);
  for (std::size_t i = 0; i < scene.surface_of.size(); ++i) {
    const std::size_t s = scene.surface_of[i];
    ++gaussians[s];
    view_sum[s] += scene.view_counts[i];
    if (scene.view_counts[i] > 0) ++seen[s];
  }
  Json out = Json::array();
  for (std::size_t s = 0; s < scene.surface_names.size(); ++s)
    out.push_back({{"name", scene.surface_names[s]},
                   {"gaussians", gaussians[s]},
                   {"seen", seen[s]},
                   {"mean_views", gaussians[s] ? view_sum[s] / gaussians[s] : 0.0}});
  return out;
}

Json SceneJson(const SynthSceneOptions& options, const SynthScene& scene, const CoverageSummary& coverage) {
  const PinholeCamera camera = SynthCamera(options);
  Json training_images = Json::array(), query_images = Json::array(), query_cameras = Json::array();
  for (const PosedImage& image : scene.training_views.images) training_images.push_back("train/" + image.name);
  for (std::size_t k = 0; k < scene.query_views.images.size(); ++k) {
    query_images.push_back("query/" + scene.query_views.images[k].name);
    query_cameras.push_back("query/" + CameraFileName(int(k)));
  }
  Json poorly_seen = RegionJson(scene.poorly_seen);
  poorly_seen["training_views"] = scene.peek_training_views;
  poorly_seen["query_views"] = scene.poorly_seen_query_views;
  poorly_seen["gaussians"] = coverage.region_gaussians;
  poorly_seen["seen_by_1_or_2_views"] = coverage.region_seen_by_1_or_2;
  poorly_seen["seen_by_more_views"] = coverage.region_seen_by_more;
  poorly_seen["unseen"] = coverage.region_unseen;
  poorly_seen["mean_abs_displacement_m"] = coverage.region_mean_abs_displacement;

  return Json{
      {"generator", "ugs-map synth"},
      {"seed", options.seed},
      {"world", {{"units", "metres"}, {"up", {0, 0, 1}}, {"room", BoxJson(scene.room)}}},
      {"camera",
       {{"width", camera.width}, {"height", camera.height}, {"fx", camera.fx}, {"fy", camera.fy},
        {"cx", camera.cx}, {"cy", camera.cy}}},
      {"options",
       {{"gaussian_spacing_m", options.gaussian_spacing},
        {"sh_degree", options.sh_degree},
        {"depth_tolerance_m", options.visibility.depth_tolerance},
        {"depth_tolerance_pixels", options.visibility.depth_tolerance_pixels},
        {"displacement_floor_m", options.imperfect.displacement_floor},
        {"displacement_at_one_view_m", options.imperfect.displacement_at_one_view},
        {"displacement_exponent", options.imperfect.displacement_exponent},
        {"log_scale_jitter", options.imperfect.log_scale_jitter}}},
      {"counts",
       {{"gaussians", scene.clean.size()},
        {"imperfect_gaussians", scene.imperfect.size()},
        {"floaters", scene.num_floaters},
        {"training_views", scene.training_views.images.size()},
        {"query_views", scene.query_views.images.size()}}},
      {"files",
       {{"map", "map.ply"},
        {"map_imperfect", "map_imperfect.ply"},
        {"training", {{"transforms", "train/transforms.json"}, {"images", training_images}}},
        {"query",
         {{"transforms", "query/transforms.json"}, {"images", query_images}, {"cameras", query_cameras}}}}},
      {"poorly_seen_region", poorly_seen},
      {"poorly_textured_region", RegionJson(scene.poorly_textured)},
      {"rest",
       {{"gaussians", coverage.rest_gaussians},
        {"seen_by_10_or_more_views", coverage.rest_seen_by_10_or_more},
        {"unseen", coverage.rest_unseen},
        {"median_views_of_seen", coverage.rest_median_views},
        {"mean_abs_displacement_m_of_seen", coverage.rest_mean_abs_displacement}}},
      {"view_count_histogram", ViewCountHistogram(scene.view_counts)},
      {"surfaces", SurfaceTable(scene)},
  };
}

void WriteTextFile(const fs::path& path, const std::string& text) {
  std::ofstream out(path);
  out << text << "\n";
  if (!out) throw std::runtime_error(path.string() + ": cannot write");
}

}  // namespace

SynthSceneReport WriteSynthScene(const std::string& directory, const SynthSceneOptions& options) {
  if (const std::string error = options.Validate(); !error.empty()) throw std::invalid_argument(error);
  const auto start = std::chrono::steady_clock::now();
  const fs::path root(directory);
  const fs::path train = root / "train", query = root / "query";
  std::error_code error;
  for (const fs::path& folder : {train / "images", query / "images", query / "cameras"}) {
    fs::create_directories(folder, error);
    if (error) throw std::runtime_error(folder.string() + ": cannot create folder: " + error.message());
  }

  SynthSceneReport report;
  double render_ms = 0;
  int num_renders = 0;
  // Training photos are written as the scene renders them for its view
  // counts, so each training view is rendered once.
  const auto write_training_photo = [&](int, const PosedImage& view, const RenderResult& render,
                                        const RenderSummary& summary) {
    WritePng((train / view.name).string(), RenderResultToImage(render));
    render_ms += summary.total_ms;
    ++num_renders;
  };
  const SynthScene scene = MakeSynthScene(options, write_training_photo);
  report.build_seconds = SecondsSince(start);

  WriteInriaPly((root / "map.ply").string(), scene.clean);
  WriteInriaPly((root / "map_imperfect.ply").string(), scene.imperfect);
  WriteTransformsJson((train / "transforms.json").string(), WithImagePaths(scene.training_views, train));

  const auto query_start = std::chrono::steady_clock::now();
  const RenderOptions render_options = SynthRenderOptions(options);
  for (std::size_t k = 0; k < scene.query_views.images.size(); ++k) {
    const PosedImage& view = scene.query_views.images[k];
    RenderSummary summary;
    const RenderResult render = Render(scene.clean, view.camera, view.cam_from_world, render_options, {}, &summary);
    WritePng((query / view.name).string(), RenderResultToImage(render));
    WriteCameraJson((query / CameraFileName(int(k))).string(), CameraJson{view.camera, view.cam_from_world});
    render_ms += summary.total_ms;
    ++num_renders;
  }
  report.query_render_seconds = SecondsSince(query_start);
  WriteTransformsJson((query / "transforms.json").string(), WithImagePaths(scene.query_views, query));

  report.coverage = SummarizeCoverage(scene);
  WriteTextFile(root / "scene.json", SceneJson(options, scene, report.coverage).dump(2));

  report.directory = directory;
  report.num_gaussians = scene.clean.size();
  report.num_imperfect_gaussians = scene.imperfect.size();
  report.num_floaters = scene.num_floaters;
  report.num_training_views = int(scene.training_views.images.size());
  report.num_query_views = int(scene.query_views.images.size());
  report.width = options.width;
  report.height = options.height;
  report.room = scene.room;
  report.mean_render_ms = num_renders ? render_ms / num_renders : 0.0;
  report.total_seconds = SecondsSince(start);
  return report;
}

}  // namespace ugs

namespace ugs {

std::string DescribeSynthSceneReport(const SynthSceneReport& r) {
  const CoverageSummary& c = r.coverage;
  const double region_share = c.region_gaussians ? 100.0 * c.region_seen_by_1_or_2 / c.region_gaussians : 0.0;
  const std::size_t rest_seen = c.rest_gaussians - c.rest_unseen;
  const double rest_share = rest_seen ? 100.0 * c.rest_seen_by_10_or_more / rest_seen : 0.0;
  const Eigen::Vector3d room = r.room.max - r.room.min;
  char text[1024];
  std::snprintf(text, sizeof(text),
                "built-in scene written to %s\n"
                "  room: %.1f x %.1f x %.1f m\n"
                "  Gaussians: %zu in map.ply; %zu in map_imperfect.ply (%zu floaters)\n"
                "  views: %d training, %d query, %dx%d\n"
                "  poorly seen region (the cabinet's back face): %zu Gaussians, %.0f%% seen by 1-2 training views, "
                "mean displacement %.1f mm\n"
                "  rest: %.0f%% of seen Gaussians seen by >= 10 views (median %.0f), mean displacement %.1f mm\n"
                "  time: %.1f s (%.1f s building incl. training photos, %.1f s query photos; %.0f ms per render)",
                r.directory.c_str(), room.x(), room.y(), room.z(), r.num_gaussians, r.num_imperfect_gaussians, r.num_floaters,
                r.num_training_views, r.num_query_views, r.width, r.height, c.region_gaussians, region_share,
                1000 * c.region_mean_abs_displacement, rest_share, c.rest_median_views,
                1000 * c.rest_mean_abs_displacement, r.total_seconds, r.build_seconds, r.query_render_seconds,
                r.mean_render_ms);
  return text;
}

}  // namespace ugs
