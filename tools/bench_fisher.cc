// ugs-bench-fisher: time of the Fisher diagonal (mapper/fisher.h) over a ring
// of views around the biker splat (152k Gaussians, from ../shared/data when
// present), against the forward renders of the same views measured in the
// same run: the ratio is what to compare across machines.
#include <CLI/CLI.hpp>

#include "bench_util.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <numbers>
#include <string>
#include <vector>

#include "ugs/formats/splat_io.h"
#include "ugs/gradients/fisher.h"
#include "ugs/gradients/projection_jacobian.h"
#include "ugs/render/rasterizer.h"

namespace {

using Clock = std::chrono::steady_clock;

double SecondsSince(Clock::time_point start) { return std::chrono::duration<double>(Clock::now() - start).count(); }


// A ring of cameras around the robust (5%-95%) bounding box's centre of an
// object-centric splat with -y up (3DGS captures from COLMAP; the biker stands
// along y), at docs/figures/biker.camera.json's placement: 1.3 box diagonals
// out, 0.1 diagonal above the centre (the ring's first camera is that one).
std::vector<ugs::PosedImage> RingOfViews(const ugs::GaussianCloud& cloud, int count, int width) {
  const auto [centre, extent] = ugs::tools::RobustCentreAndExtent(cloud);
  ugs::PinholeCamera camera;  // biker.camera.json's 600 px focal at 640 px, scaled
  camera.width = width;
  camera.height = width * 3 / 4;
  camera.fx = camera.fy = 600.0 * width / 640.0;
  camera.cx = 0.5 * camera.width - 0.5;
  camera.cy = 0.5 * camera.height - 0.5;
  std::vector<ugs::PosedImage> views(count);
  for (int k = 0; k < count; ++k) {
    const double angle = 2.0 * std::numbers::pi * k / count;
    const Eigen::Vector3d eye =
        centre + extent * Eigen::Vector3d(1.3 * std::sin(angle), -0.1, -1.3 * std::cos(angle));
    views[k].name = "ring_" + std::to_string(k);
    views[k].camera = camera;
    views[k].cam_from_world = ugs::CamFromWorldLookingAt(eye, centre, Eigen::Vector3d(0, -1, 0));
  }
  return views;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Benchmark the Fisher diagonal against forward renders of the same views"};
  int num_views = 100, width = 256, threads = 0;
  std::string biker = ugs::tools::SharedDataDir() + "/splats/playcanvas_biker.compressed.ply";
  std::string output = "rgb", csv;
  bool include_higher_sh = false;
  app.add_option("--views", num_views, "Views in the ring")->check(CLI::PositiveNumber);
  app.add_option("--width", width, "Image width (height = 3/4 of it)")->check(CLI::PositiveNumber);
  app.add_option("--threads", threads, "Threads (0: all cores)")->check(CLI::NonNegativeNumber);
  app.add_option("--output", output, "Differentiated output")->check(CLI::IsMember({"rgb", "depth", "rgb+depth"}));
  app.add_flag("--include-higher-sh", include_higher_sh, "Also every f_rest coefficient");
  app.add_option("--csv", csv, "Also write the Fisher CSV here");
  app.add_option("--biker", biker, "The biker splat (skipped when absent)");
  CLI11_PARSE(app, argc, argv);

  if (!std::filesystem::exists(biker)) {
    std::printf("biker splat not found at %s: skipped (set UGS_SHARED_DATA)\n", biker.c_str());
    return 0;
  }
  try {
    const ugs::GaussianCloud cloud = ugs::ReadSplatFile(biker);
    const std::vector<ugs::PosedImage> views = RingOfViews(cloud, num_views, width);
    const ugs::PinholeCamera& camera = views.front().camera;
    std::printf("biker: %zu Gaussians, SH degree %d; %d views at %dx%d; threads %d (0 = all)\n", cloud.size(),
                cloud.sh_degree, num_views, camera.width, camera.height, threads);

    ugs::FisherOptions options;
    options.output = output == "rgb" ? ugs::FisherOutput::kRgb
                     : output == "depth" ? ugs::FisherOutput::kDepth
                                         : ugs::FisherOutput::kRgbAndDepth;
    options.include_higher_sh = include_higher_sh;
    options.render.num_threads = threads;

    // The baseline as a careful caller renders many views: one Renderer.
    ugs::Renderer renderer;
    ugs::RenderResult render;
    ugs::RenderSummary summary;
    renderer.Render(cloud, camera, views.front().cam_from_world, options.render, {}, &render);  // warm-up
    auto start = Clock::now();
    std::size_t evaluations = 0;
    for (const ugs::PosedImage& view : views) {
      renderer.Render(cloud, view.camera, view.cam_from_world, options.render, {}, &render, &summary);
      evaluations += summary.num_evaluations;
    }
    const double forward_s = SecondsSince(start);

    start = Clock::now();
    const ugs::FisherDiagonal fisher = ugs::AccumulateFisher(cloud, views, options);
    const double fisher_s = SecondsSince(start);

    std::size_t informed = 0;
    for (std::size_t i = 0; i < fisher.num_gaussians; ++i)
      informed += fisher.at(i, ugs::kParamOpacityLogit) > 0.0;
    const double pixels = static_cast<double>(camera.width) * camera.height * num_views;
    std::printf("forward renders: %8.2f s  (%7.1f ms/view, %.1f evaluations/px)\n", forward_s,
                1e3 * forward_s / num_views, evaluations / pixels);
    std::printf("fisher (%s):%*s %8.2f s  (%7.1f ms/view), %zu Gaussians with information\n", output.c_str(),
                static_cast<int>(9 - output.size()), "", fisher_s, 1e3 * fisher_s / num_views, informed);
    std::printf("ratio fisher / forward: %.2f\n", fisher_s / forward_s);
    if (!csv.empty()) {
      ugs::WriteFisherCsv(csv, fisher);
      std::printf("wrote %s\n", csv.c_str());
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "ugs-bench-fisher: %s\n", e.what());
    return 1;
  }
  return 0;
}
