// ugs-bench-render: speed of the CPU rasterizer on the biker splat (152k, from
// ../shared/data when present) and on the built-in scene, at 640x480, 512 and
// 256 px wide; the speed-up over the slow reference renderer is measured in
// the same run, on the same scenes, at a small size the reference can afford.
#include <CLI/CLI.hpp>

#include "bench_util.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include "render_support/reference_renderer.h"
#include "ugs/formats/splat_io.h"
#include "ugs/mapper/synth_scene.h"
#include "ugs/render/rasterizer.h"

namespace {

using ugs::GaussianCloud;
using ugs::PinholeCamera;
using ugs::Rigid3d;
using Clock = std::chrono::steady_clock;

struct BenchScene {
  std::string name;
  GaussianCloud cloud;
  Rigid3d cam_from_world;
  double focal_at_640 = 525.0;
};

double Percentile(std::vector<double> values, double q) {
  std::sort(values.begin(), values.end());
  return values[static_cast<std::size_t>(q * (values.size() - 1) + 0.5)];
}

// A view of an object-centric splat: from the robust bounding box's centre,
// backed off along one horizontal axis. 3DGS captures from COLMAP have -y up.
Rigid3d ObjectView(const GaussianCloud& cloud) {
  const auto [centre, extent] = ugs::tools::RobustCentreAndExtent(cloud);
  return ugs::CamFromWorldLookingAt(centre + Eigen::Vector3d(0.0, -0.25 * extent, -0.9 * extent), centre, Eigen::Vector3d(0, -1, 0));
}

PinholeCamera CameraOfWidth(int width, double focal_at_640) {
  PinholeCamera camera;
  camera.width = width;
  camera.height = width * 3 / 4;
  camera.fx = camera.fy = focal_at_640 * width / 640.0;
  camera.cx = 0.5 * camera.width - 0.5;
  camera.cy = 0.5 * camera.height - 0.5;
  return camera;
}

void BenchResolution(const BenchScene& scene, int width, int repeats, const ugs::RenderOptions& options) {
  const PinholeCamera camera = CameraOfWidth(width, scene.focal_at_640);
  std::vector<double> total, preprocess, blend;
  ugs::RenderSummary summary;
  ugs::Renderer renderer;  // reused across frames, as a caller rendering many views would
  ugs::RenderResult result;
  renderer.Render(scene.cloud, camera, scene.cam_from_world, options, {}, &result, &summary);  // warm-up
  for (int r = 0; r < repeats; ++r) {
    renderer.Render(scene.cloud, camera, scene.cam_from_world, options, {}, &result, &summary);
    total.push_back(summary.total_ms);
    preprocess.push_back(summary.preprocess_ms);
    blend.push_back(summary.blend_ms);
  }
  const double blend_ms = Percentile(blend, 0.5);
  const double pixels = static_cast<double>(camera.width) * camera.height;
  std::printf("%-10s %4dx%-4d %9.2f %10.2f %8.2f %9zu %10zu %9.1f %10.0f %9.2f\n", scene.name.c_str(),
              camera.width, camera.height, Percentile(total, 0.5), Percentile(preprocess, 0.5), blend_ms, summary.num_visible, summary.num_tile_intersections,
              summary.num_evaluations / pixels, summary.num_evaluations / (blend_ms * 1e3),
              static_cast<double>(summary.peak_scratch_bytes) / scene.cloud.ByteSize());
}

void BenchAgainstReference(const BenchScene& scene, int width, const ugs::RenderOptions& options) {
  const PinholeCamera camera = CameraOfWidth(width, scene.focal_at_640);
  auto start = Clock::now();
  const ugs::RenderResult reference = ugs::testing::ReferenceRender(scene.cloud, camera, scene.cam_from_world, options);
  const double reference_ms = std::chrono::duration<double, std::milli>(Clock::now() - start).count();
  std::vector<double> fast_ms;
  ugs::RenderResult fast;
  for (int r = 0; r < 5; ++r) {
    start = Clock::now();
    fast = ugs::Render(scene.cloud, camera, scene.cam_from_world, options);
    fast_ms.push_back(std::chrono::duration<double, std::milli>(Clock::now() - start).count());
  }
  float max_diff = 0.f;
  for (std::size_t i = 0; i < fast.rgb.size(); ++i) max_diff = std::max(max_diff, std::abs(fast.rgb[i] - reference.rgb[i]));
  const double fast_median = Percentile(fast_ms, 0.5);
  std::printf("%-10s %4dx%-4d reference %10.1f ms, fast %8.2f ms, speed-up %8.0fx, max |rgb diff| %.2g\n",
              scene.name.c_str(), camera.width, camera.height, reference_ms, fast_median, reference_ms / fast_median,
              max_diff);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Benchmark the CPU Gaussian rasterizer (ms per frame, evaluations/s, speed-up over the reference)"};
  int repeats = 10, threads = 0, reference_width = 128;
  std::string biker = ugs::tools::SharedDataDir() + "/splats/playcanvas_biker.compressed.ply";
  app.add_option("--repeats", repeats, "Timed renders per resolution (median reported)")->check(CLI::PositiveNumber);
  app.add_option("--threads", threads, "Renderer threads (0: all cores)")->check(CLI::NonNegativeNumber);
  app.add_option("--reference-width", reference_width, "Image width of the reference comparison")
      ->check(CLI::PositiveNumber);
  app.add_option("--biker", biker, "The biker splat (skipped when absent)");
  bool opacity_aware = false;
  app.add_flag("--opacity-aware", opacity_aware, "gsplat's opacity-aware footprint instead of INRIA's 3 sigma");
  CLI11_PARSE(app, argc, argv);

  try {
    std::vector<BenchScene> scenes;
    if (std::filesystem::exists(biker)) {
      BenchScene scene{"biker", ugs::ReadSplatFile(biker), {}};
      scene.cam_from_world = ObjectView(scene.cloud);
      scene.focal_at_640 = 600.0;
      scenes.push_back(std::move(scene));
    } else {
      std::printf("biker splat not found at %s: skipped (set UGS_SHARED_DATA)\n", biker.c_str());
    }
    {
      auto t0 = Clock::now();
      ugs::SynthScene synth = ugs::MakeSynthScene(ugs::SynthSceneOptions{});
      std::printf("built-in scene synthesised in %.1f s\n",
                  std::chrono::duration<double>(Clock::now() - t0).count());
      BenchScene scene{"built-in", std::move(synth.clean), synth.query_views.images.front().cam_from_world};
      scenes.push_back(std::move(scene));
    }

    ugs::RenderOptions options;
    options.num_threads = threads;
    if (opacity_aware) options.extent = ugs::FootprintExtent::kOpacityAware;
    std::printf("threads: %d (0 = all), footprint: %s\n", threads, opacity_aware ? "opacity-aware" : "3 sigma");
    std::printf("%-10s %-9s %9s %10s %8s %9s %10s %9s %10s %9s\n", "scene", "size", "total_ms", "preprocess",
                "blend", "visible", "tile_pairs", "eval/px", "Meval/s", "mem/map");
    for (const BenchScene& scene : scenes) {
      std::printf("%-10s %zu Gaussians, %.1f MB of parameters\n", scene.name.c_str(), scene.cloud.size(),
                  scene.cloud.ByteSize() / 1e6);
      for (int width : {640, 512, 256}) BenchResolution(scene, width, repeats, options);
    }
    for (const BenchScene& scene : scenes) BenchAgainstReference(scene, reference_width, options);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "ugs-bench-render: %s\n", e.what());
    return 1;
  }
  return 0;
}
