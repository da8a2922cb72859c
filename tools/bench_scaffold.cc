// ugs-bench-scaffold: cost of the Scaffold-GS decoder (ugs/render/
// scaffold_decoder.h) in ms per 100k visible anchors, single-threaded and on
// all threads, against a plain per-anchor loop decode measured in the same
// run (the baseline), and the decode's share of a full render (decode +
// rasterize the decoded cloud) at 640x480 and 256 px wide.
//
// The model is synthetic, built here from the built-in scene: anchors are the
// occupied cells of a voxel grid over its Gaussians (the reference's
// voxelize_sample), each anchor's k offsets reproduce the spread of the
// Gaussians in its cell, the MLPs have PyTorch's default initialisation
// (F = 32, k = 10), and the opacity biases are set so that ~40 % of the neural
// Gaussians are kept; the views are the scene's query cameras.
#include <CLI/CLI.hpp>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <random>
#include <string>
#include <vector>

#include <tbb/task_arena.h>

#include "synthetic_scaffold.h"
#include "ugs/mapper/synth_scene.h"
#include "ugs/render/rasterizer.h"
#include "ugs/render/scaffold_decoder.h"

namespace {

using ugs::GaussianCloud;
using ugs::ScaffoldGsModel;
using Clock = std::chrono::steady_clock;

double MsSince(Clock::time_point start) {
  return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}


// The baseline: the decode as plain per-anchor loops (one matrix-vector
// product per layer, no GEMM), single-threaded, over the given anchors.
// Returns the kept count; *opacity_pre (optional) gets every tanh input.
std::size_t PlainDecode(const ScaffoldGsModel& model, const std::vector<uint32_t>& visible,
                        const Eigen::Vector3f& centre, GaussianCloud* out, std::vector<float>* opacity_pre = nullptr) {
  const int f = model.config.feat_dim, k = model.config.n_offsets;
  std::vector<float> x(f + 3), h(f), y(7 * k);
  const auto layer = [](const ugs::LinearLayer& l, const float* in, float* o, bool relu) {
    for (int r = 0; r < l.out; ++r) {
      float sum = l.bias[r];
      for (int c = 0; c < l.in; ++c) sum += l.weight[std::size_t(r) * l.in + c] * in[c];
      o[r] = relu ? std::max(sum, 0.0f) : sum;
    }
  };
  out->sh_degree = 0;
  out->means.clear();
  out->log_scales.clear();
  out->rotations.clear();
  out->opacity_logits.clear();
  out->sh.clear();
  if (opacity_pre) opacity_pre->clear();
  std::vector<float> opacity(k), cov(7 * k), colour(3 * k);
  for (uint32_t a : visible) {
    const float* p = &model.anchors[3 * std::size_t(a)];
    const Eigen::Vector3f view = Eigen::Vector3f(p[0], p[1], p[2]) - centre;
    std::copy_n(&model.features[std::size_t(a) * f], f, x.begin());
    for (int c = 0; c < 3; ++c) x[f + c] = view[c] / view.norm();
    layer(model.opacity_mlp.hidden, x.data(), h.data(), true);
    layer(model.opacity_mlp.output, h.data(), opacity.data(), false);
    if (opacity_pre) opacity_pre->insert(opacity_pre->end(), opacity.begin(), opacity.end());
    layer(model.cov_mlp.hidden, x.data(), h.data(), true);
    layer(model.cov_mlp.output, h.data(), cov.data(), false);
    layer(model.color_mlp.hidden, x.data(), h.data(), true);
    layer(model.color_mlp.output, h.data(), colour.data(), false);
    const float* s = &model.scalings[6 * std::size_t(a)];
    for (int j = 0; j < k; ++j) {
      const float alpha = std::tanh(opacity[j]);
      if (!(alpha > 0.0f)) continue;
      for (int c = 0; c < 3; ++c) {
        out->means.push_back(p[c] + model.offsets[(std::size_t(a) * k + j) * 3 + c] * std::exp(s[c]));
        out->log_scales.push_back(s[3 + c] + std::log(1.0f / (1.0f + std::exp(-cov[7 * j + c]))));
        out->sh.push_back((1.0f / (1.0f + std::exp(-colour[3 * j + c])) - 0.5f) / float(ugs::kShC0));
      }
      out->rotations.insert(out->rotations.end(), &cov[7 * j + 3], &cov[7 * j + 7]);
      out->opacity_logits.push_back(std::log(alpha / std::max(1.0f - alpha, 1e-7f)));
    }
  }
  return out->opacity_logits.size();
}


struct Totals {
  double ms = 0, prefilter_ms = 0, mlp_ms = 0;
  std::size_t visible = 0, kept = 0, neural = 0;
  void Add(const ugs::ScaffoldDecodeSummary& s, int k) {
    ms += s.total_ms;
    prefilter_ms += s.prefilter_ms;
    mlp_ms += s.mlp_ms;
    visible += s.num_visible_anchors;
    kept += s.num_kept;
    neural += s.num_visible_anchors * k;
  }
  double PerHundredK(double value) const { return visible ? value * 1e5 / visible : 0.0; }
};

// Decodes every view with `threads` threads, `repeats` times (the fastest
// pass reported: the machine is shared).
Totals DecodeAll(const ScaffoldGsModel& model, const std::vector<ugs::PosedImage>& views, int threads, int repeats) {
  ugs::ScaffoldDecoder decoder;
  ugs::ScaffoldDecodeOptions options;
  options.num_threads = threads;
  GaussianCloud cloud;
  std::vector<uint32_t> elements;
  ugs::ScaffoldDecodeSummary summary;
  decoder.Decode(model, views.front().camera, views.front().cam_from_world, options, &cloud, &elements);  // warm-up
  Totals best;
  for (int r = 0; r < repeats; ++r) {
    Totals pass;
    for (const ugs::PosedImage& view : views) {
      decoder.Decode(model, view.camera, view.cam_from_world, options, &cloud, &elements, &summary);
      pass.Add(summary, model.config.n_offsets);
    }
    if (r == 0 || pass.ms < best.ms) best = pass;
  }
  return best;
}

// Decode + rasterize per view at the views' camera scaled to `width`; the
// fastest of `repeats` passes after a warm-up pass.
void FullRender(const ScaffoldGsModel& model, const GaussianCloud& explicit_cloud,
                const std::vector<ugs::PosedImage>& views, int width, int threads, int repeats) {
  ugs::ScaffoldDecoder decoder;
  ugs::ScaffoldDecodeOptions decode_options;
  decode_options.num_threads = threads;
  ugs::RenderOptions render_options;
  render_options.near_plane = 0.2;  // Scaffold-GS's rasterizer
  render_options.num_threads = threads;
  ugs::Renderer renderer, explicit_renderer;
  ugs::RenderResult result;
  GaussianCloud cloud;
  ugs::ScaffoldDecodeSummary decode_summary;
  ugs::RenderSummary render_summary;
  double decode_ms = 0, render_ms = 0, explicit_ms = 0;
  std::size_t kept = 0;
  for (int pass = 0; pass <= repeats; ++pass) {  // pass 0 warms the buffers up
    double pass_decode = 0, pass_render = 0, pass_explicit = 0;
    kept = 0;
    for (const ugs::PosedImage& view : views) {
      const ugs::PinholeCamera camera = view.camera.width == width ? view.camera : view.camera.Scaled(width);
      decoder.Decode(model, camera, view.cam_from_world, decode_options, &cloud, nullptr, &decode_summary);
      renderer.Render(cloud, camera, view.cam_from_world, render_options, {}, &result, &render_summary);
      pass_decode += decode_summary.total_ms;
      pass_render += render_summary.total_ms;
      kept += decode_summary.num_kept;
      explicit_renderer.Render(explicit_cloud, camera, view.cam_from_world, render_options, {}, &result,
                               &render_summary);
      pass_explicit += render_summary.total_ms;
    }
    if (pass == 1 || (pass > 1 && pass_decode + pass_render < decode_ms + render_ms)) {
      decode_ms = pass_decode;
      render_ms = pass_render;
      explicit_ms = pass_explicit;
    }
  }
  const double n = static_cast<double>(views.size());
  const ugs::PinholeCamera camera = views.front().camera.Scaled(width);
  std::printf("%4dx%-4d %9.2f %10.2f %10.2f %8.1f %% %12.0f %15.2f\n", camera.width, camera.height, decode_ms / n,
              render_ms / n, (decode_ms + render_ms) / n, 100.0 * decode_ms / (decode_ms + render_ms), kept / n,
              explicit_ms / n);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Benchmark the Scaffold-GS decoder: ms per 100k visible anchors, and its share of a full render"};
  int repeats = 3, threads = 0;
  double voxel = 0.04, kept_fraction = 0.4;
  bool small = false;
  int only_decode = 0;
  app.add_option("--repeats", repeats, "Timed passes over the views (the fastest reported)")
      ->check(CLI::PositiveNumber);
  app.add_option("--threads", threads, "Threads of the 'all threads' runs (0: all cores)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--voxel", voxel, "Anchor voxel size in metres")->check(CLI::PositiveNumber);
  app.add_option("--kept", kept_fraction, "Target fraction of kept neural Gaussians")->check(CLI::Range(0.01, 0.99));
  app.add_flag("--small", small, "The small built-in scene (6 cm spacing, 320x240), for a quick run");
  app.add_option("--only-decode", only_decode, "Only decode the views this many times (for a profiler)");
  CLI11_PARSE(app, argc, argv);

  try {
    auto start = Clock::now();
    const ugs::SynthSceneOptions scene_options = small ? ugs::SynthSceneOptions::Small() : ugs::SynthSceneOptions{};
    const ugs::SynthScene scene = ugs::MakeSynthScene(scene_options);
    std::printf("built-in scene: %zu Gaussians, synthesised in %.1f s\n", scene.clean.size(), MsSince(start) / 1e3);
    start = Clock::now();
    ScaffoldGsModel model = ugs::tools::VoxelisedScaffoldModel(scene.clean, voxel, 7);
    const std::vector<ugs::PosedImage>& views = scene.query_views.images;
    ugs::tools::CalibrateKeptFraction(&model, views, kept_fraction);
    if (std::string error = model.Validate(); !error.empty()) throw std::runtime_error(error);
    std::printf("Scaffold-GS model: %zu anchors (voxel %.3f m), F = %d, k = %d, %.1f MB; built in %.1f s\n",
                model.num_anchors(), voxel, model.config.feat_dim, model.config.n_offsets, model.ByteSize() / 1e6,
                MsSince(start) / 1e3);
    std::printf("%zu query views at %dx%d, near plane 0.2\n\n", views.size(), views.front().camera.width,
                views.front().camera.height);

    if (only_decode > 0) {
      const Totals t = DecodeAll(model, views, threads, only_decode);
      std::printf("decode: %.2f ms per 100k visible anchors\n", t.PerHundredK(t.ms));
      return 0;
    }

    // The baseline: the decoder's prefilter, then plain loops over the
    // visible anchors, all on one thread.
    GaussianCloud plain_cloud;
    double plain_ms = 0, plain_prefilter_ms = 0;
    std::size_t plain_visible = 0, plain_kept = 0;
    tbb::task_arena(1).execute([&] {
      for (const ugs::PosedImage& view : views) {
        const auto t0 = Clock::now();
        const std::vector<uint32_t> visible = ugs::PrefilterAnchors(model, view.camera, view.cam_from_world, 0.2);
        plain_prefilter_ms += MsSince(t0);
        const auto t1 = Clock::now();
        plain_kept += PlainDecode(model, visible, ugs::CameraCentreInWorld(view.cam_from_world).cast<float>(),
                                  &plain_cloud);
        plain_ms += MsSince(t1);
        plain_visible += visible.size();
      }
    });

    const Totals one = DecodeAll(model, views, 1, repeats);
    const Totals all = DecodeAll(model, views, threads, repeats);
    std::printf("per view: %.0f visible anchors (%.1f %% of the model), %.0f kept neural Gaussians (%.1f %% of "
                "the visible anchors' %d each)\n",
                double(one.visible) / views.size(), 100.0 * one.visible / (views.size() * model.num_anchors()),
                double(one.kept) / views.size(), 100.0 * one.kept / one.neural, model.config.n_offsets);
    std::printf("%-34s %12s %12s %12s\n", "decode, ms per 100k visible anchors", "total", "prefilter", "mlp+output");
    std::printf("%-34s %12.2f %12.2f %12.2f   (kept %zu, decoder %zu)\n", "baseline: plain loops, 1 thread",
                1e5 * (plain_ms + plain_prefilter_ms) / plain_visible, 1e5 * plain_prefilter_ms / plain_visible,
                1e5 * plain_ms / plain_visible, plain_kept, one.kept);
    std::printf("%-34s %12.2f %12.2f %12.2f   speed-up over the baseline %.1fx\n", "decoder, 1 thread",
                one.PerHundredK(one.ms), one.PerHundredK(one.prefilter_ms), one.PerHundredK(one.mlp_ms),
                (plain_ms + plain_prefilter_ms) / one.ms);
    std::printf("%-34s %12.2f %12.2f %12.2f   speed-up over 1 thread %.2fx\n",
                threads == 0 ? "decoder, all threads" : ("decoder, " + std::to_string(threads) + " threads").c_str(),
                all.PerHundredK(all.ms), all.PerHundredK(all.prefilter_ms), all.PerHundredK(all.mlp_ms),
                one.ms / all.ms);
    std::printf("(prefilter per 100k anchors of the model: %.2f ms, 1 thread)\n\n",
                1e5 * one.prefilter_ms / (views.size() * model.num_anchors()));

    std::printf("full render per view, %s threads: decode + rasterize the decoded cloud\n",
                threads == 0 ? "all" : std::to_string(threads).c_str());
    std::printf("%-9s %9s %10s %10s %10s %12s %15s\n", "size", "decode_ms", "render_ms", "total_ms", "decode",
                "kept/view", "explicit_ms");
    for (int width : {640, 256}) FullRender(model, scene.clean, views, width, threads, repeats);
    std::printf("(explicit_ms: the scene's own %zu Gaussians rendered from the same views, for scale)\n",
                scene.clean.size());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "ugs-bench-scaffold: %s\n", e.what());
    return 1;
  }
  return 0;
}
