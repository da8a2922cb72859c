// ugs-bench-scaffold-fisher: time of the Scaffold-GS Fisher diagonal
// (ugs/gradients/scaffold_fisher.h: offsets and anchor features, exact) per
// view, against a decode + forward render of the same views measured in the
// same run (the ratio is what to compare across machines), and the error of
// the per-Gaussian approximation that drops the cross terms between an
// anchor's Gaussians, against the exact value, over the anchors.
//
// The model is synthetic, as ugs-bench-scaffold's (bench_scaffold.cc; the
// construction is repeated here, a bench is one file): anchors are the
// occupied cells of a voxel grid over the built-in scene's Gaussians, each
// anchor's k offsets reproduce the spread of its cell's Gaussians, the MLPs
// have PyTorch's default initialisation (F = 32, k = 10), and the opacity
// biases are set so that ~40 % of the neural Gaussians are kept. The views
// are the scene's query cameras at --width.
#include <CLI/CLI.hpp>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <map>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "ugs/gradients/fisher.h"
#include "ugs/gradients/scaffold_fisher.h"
#include "synthetic_scaffold.h"
#include "ugs/mapper/synth_scene.h"
#include "ugs/render/internal/scaffold_decode.h"
#include "ugs/render/rasterizer.h"
#include "ugs/render/scaffold_decoder.h"

namespace {

using ugs::GaussianCloud;
using ugs::ScaffoldGsModel;
using Clock = std::chrono::steady_clock;

double SecondsSince(Clock::time_point start) { return std::chrono::duration<double>(Clock::now() - start).count(); }

// Wall and process CPU time of a span: the machine is shared, and the CPU
// time (all threads) is the steadier figure under load.
struct Timer {
  Clock::time_point wall = Clock::now();
  std::clock_t cpu = std::clock();
  double WallSeconds() const { return SecondsSince(wall); }
  double CpuSeconds() const { return double(std::clock() - cpu) / CLOCKS_PER_SEC; }
};



double Percentile(std::vector<double> values, double q) {
  if (values.empty()) return 0.0;
  std::sort(values.begin(), values.end());
  return values[static_cast<std::size_t>(q * (values.size() - 1) + 0.5)];
}

struct ForwardTotals {
  double decode_s = 0, render_s = 0, decode_cpu_s = 0, render_cpu_s = 0;
  std::size_t kept = 0, visible = 0;
};

// The baseline as a careful caller renders many views: one decoder, one renderer.
ForwardTotals DecodeAndRender(const ScaffoldGsModel& model, const std::vector<ugs::PosedImage>& views,
                              const ugs::ScaffoldFisherOptions& options) {
  ugs::ScaffoldDecoder decoder;
  ugs::Renderer renderer;
  ugs::RenderResult render;
  GaussianCloud cloud;
  ugs::ScaffoldDecodeOptions decode = options.decode;
  decode.num_threads = options.render.num_threads;
  decoder.Decode(model, views.front().camera, views.front().cam_from_world, decode, &cloud, nullptr);  // warm-up
  renderer.Render(cloud, views.front().camera, views.front().cam_from_world, options.render, {}, &render);
  ForwardTotals totals;
  for (const ugs::PosedImage& view : views) {
    ugs::ScaffoldDecodeSummary summary;
    const Timer decode_timer;
    decoder.Decode(model, view.camera, view.cam_from_world, decode, &cloud, nullptr, &summary);
    totals.decode_s += decode_timer.WallSeconds();
    totals.decode_cpu_s += decode_timer.CpuSeconds();
    const Timer render_timer;
    renderer.Render(cloud, view.camera, view.cam_from_world, options.render, {}, &render);
    totals.render_s += render_timer.WallSeconds();
    totals.render_cpu_s += render_timer.CpuSeconds();
    totals.kept += summary.num_kept;
    totals.visible += summary.num_visible_anchors;
  }
  return totals;
}

// The explicit Fisher (means, scales, ..., 14 per Gaussian) of every view's
// decoded cloud, for scale: what a per-Gaussian pass costs on the same clouds.
std::pair<double, double> ExplicitFisherSeconds(const ScaffoldGsModel& model, const std::vector<ugs::PosedImage>& views,
                                                const ugs::ScaffoldFisherOptions& options) {
  ugs::ScaffoldDecoder decoder;
  GaussianCloud cloud;
  ugs::FisherOptions explicit_options;
  explicit_options.output = options.output;
  explicit_options.render = options.render;
  double wall = 0, cpu = 0;
  for (const ugs::PosedImage& view : views) {
    decoder.Decode(model, view.camera, view.cam_from_world, options.decode, &cloud, nullptr);
    const Timer timer;
    ugs::AccumulateFisher(cloud, {view}, explicit_options);
    wall += timer.WallSeconds();
    cpu += timer.CpuSeconds();
  }
  return {wall, cpu};
}

// Per anchor with information: the approximation's relative error of the
// trace (sum over the F entries) and of the entries (L1 over F).
void PrintApproximationError(const ugs::ScaffoldFisherDiagonal& exact, const ugs::ScaffoldFisherDiagonal& approx) {
  std::vector<double> trace_error, entry_error, ratio;
  const int f = exact.feat_dim;
  for (std::size_t a = 0; a < exact.num_anchors; ++a) {
    double e_sum = 0, a_sum = 0, diff = 0;
    for (int i = 0; i < f; ++i) {
      const double e = exact.features[a * f + i], x = approx.features[a * f + i];
      e_sum += e;
      a_sum += x;
      diff += std::abs(x - e);
    }
    if (!(e_sum > 0)) continue;
    trace_error.push_back(std::abs(a_sum - e_sum) / e_sum);
    entry_error.push_back(diff / e_sum);
    ratio.push_back(a_sum / e_sum);
  }
  std::printf("cross-term-dropping approximation vs exact, over %zu anchors with information:\n", trace_error.size());
  std::printf("  relative error of the anchor's trace  : median %.3f, p90 %.3f\n", Percentile(trace_error, 0.5),
              Percentile(trace_error, 0.9));
  std::printf("  L1 relative error of its F entries    : median %.3f, p90 %.3f\n", Percentile(entry_error, 0.5),
              Percentile(entry_error, 0.9));
  std::printf("  approx / exact trace                  : p10 %.3f, median %.3f, p90 %.3f\n", Percentile(ratio, 0.1),
              Percentile(ratio, 0.5), Percentile(ratio, 0.9));
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Benchmark the Scaffold-GS Fisher diagonal against decode + render of the same views"};
  int num_views = 20, width = 256, threads = 0;
  double voxel = 0.04, kept_fraction = 0.4;
  bool small = false, skip_explicit = false;
  std::string output = "rgb";
  app.add_option("--views", num_views, "Query views used (at most the scene's 20)")->check(CLI::PositiveNumber);
  app.add_option("--width", width, "Image width (height = 3/4 of it)")->check(CLI::PositiveNumber);
  app.add_option("--threads", threads, "Threads (0: all cores)")->check(CLI::NonNegativeNumber);
  app.add_option("--voxel", voxel, "Anchor voxel size in metres")->check(CLI::PositiveNumber);
  app.add_option("--kept", kept_fraction, "Target fraction of kept neural Gaussians")->check(CLI::Range(0.01, 0.99));
  app.add_option("--output", output, "Differentiated output")->check(CLI::IsMember({"rgb", "depth", "rgb+depth"}));
  app.add_flag("--small", small, "The small built-in scene (6 cm spacing), for a quick run");
  app.add_flag("--skip-explicit", skip_explicit, "Skip the explicit Fisher of the decoded clouds");
  CLI11_PARSE(app, argc, argv);

  try {
    auto start = Clock::now();
    const ugs::SynthSceneOptions scene_options = small ? ugs::SynthSceneOptions::Small() : ugs::SynthSceneOptions{};
    const ugs::SynthScene scene = ugs::MakeSynthScene(scene_options);
    std::printf("built-in scene: %zu Gaussians, synthesised in %.1f s\n", scene.clean.size(), SecondsSince(start));
    std::vector<ugs::PosedImage> views = scene.query_views.images;
    views.resize(std::min<std::size_t>(views.size(), num_views));
    for (ugs::PosedImage& view : views) view.camera = view.camera.Scaled(width);
    ScaffoldGsModel model = ugs::tools::VoxelisedScaffoldModel(scene.clean, voxel, 7);
    ugs::tools::CalibrateKeptFraction(&model, views, kept_fraction);
    if (std::string error = model.Validate(); !error.empty()) throw std::runtime_error(error);

    ugs::ScaffoldFisherOptions options;
    options.output = output == "rgb" ? ugs::FisherOutput::kRgb
                     : output == "depth" ? ugs::FisherOutput::kDepth
                                         : ugs::FisherOutput::kRgbAndDepth;
    options.render.near_plane = 0.2;  // Scaffold-GS's rasterizer and prefilter
    options.render.num_threads = threads;
    const ForwardTotals forward = DecodeAndRender(model, views, options);
    const double n = static_cast<double>(views.size());
    std::printf("Scaffold-GS model: %zu anchors (voxel %.3f m), F = %d, k = %d; %zu views at %dx%d, threads %d "
                "(0 = all)\n",
                model.num_anchors(), voxel, model.config.feat_dim, model.config.n_offsets, views.size(),
                views.front().camera.width, views.front().camera.height, threads);
    std::printf("per view: %.0f visible anchors, %.0f kept neural Gaussians (%.1f %%)\n\n", forward.visible / n,
                forward.kept / n, 100.0 * forward.kept / (forward.visible * model.config.n_offsets));

    const Timer exact_timer;
    const ugs::ScaffoldFisherDiagonal exact = ugs::AccumulateScaffoldFisher(model, views, options);
    const double exact_s = exact_timer.WallSeconds(), exact_cpu_s = exact_timer.CpuSeconds();
    options.drop_feature_cross_terms = true;
    const Timer approx_timer;
    const ugs::ScaffoldFisherDiagonal approx = ugs::AccumulateScaffoldFisher(model, views, options);
    const double approx_s = approx_timer.WallSeconds(), approx_cpu_s = approx_timer.CpuSeconds();
    options.drop_feature_cross_terms = false;
    const auto [explicit_s, explicit_cpu_s] =
        skip_explicit ? std::pair<double, double>{0, 0} : ExplicitFisherSeconds(model, views, options);

    const double base_s = forward.decode_s + forward.render_s;
    const double base_cpu_s = forward.decode_cpu_s + forward.render_cpu_s;
    const auto row = [&](const std::string& name, double wall, double cpu, const char* note) {
      std::printf("%-44s %9.1f %9.1f %s\n", name.c_str(), 1e3 * wall / n, 1e3 * cpu / n, note);
    };
    std::printf("%-44s %9s %9s\n", "per view", "wall ms", "cpu ms");
    row("decode", forward.decode_s, forward.decode_cpu_s, "");
    row("forward render of the decoded cloud", forward.render_s, forward.render_cpu_s, "");
    row("scaffold Fisher, exact (" + output + ")", exact_s, exact_cpu_s, "");
    row("scaffold Fisher, cross terms dropped", approx_s, approx_cpu_s, "");
    if (!skip_explicit) row("explicit Fisher of the decoded cloud", explicit_s, explicit_cpu_s, "(decode not counted)");
    std::printf("ratio exact Fisher / (decode + render): %.1f wall, %.1f cpu\n", exact_s / base_s,
                exact_cpu_s / base_cpu_s);
    std::printf("mean kept fraction %.3f\n\n", exact.mean_kept_fraction);
    PrintApproximationError(exact, approx);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "ugs-bench-scaffold-fisher: %s\n", e.what());
    return 1;
  }
  return 0;
}
