// ugs-uncertainty-evidence: runs the experiment of docs/uncertainty.md ("What
// the built-in scene shows") and prints its figures: on the built-in scene,
// bake from a training set that leaves one region seen by only one or two
// grazing views, and compare baked and rendered uncertainty over that region
// with those over well-seen surfaces. --figures DIR also writes, for the
// evaluation view with the most region pixels, its render and U false-colour
// maps with the region outlined (a query view when one qualifies).
#include <CLI/CLI.hpp>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "ugs/formats/camera_set.h"
#include "ugs/formats/image.h"
#include "ugs/formats/map_file.h"
#include "ugs/fixtures/uncertainty_evidence.h"
#include "ugs/render/render_output.h"
#include "scene_training.h"

namespace {

// "xmin,ymin,zmin,xmax,ymax,zmax" in metres.
ugs::AxisAlignedBox ParseBox(const std::string& text) {
  std::vector<double> values;
  std::stringstream in(text);
  std::string item;
  while (std::getline(in, item, ',')) values.push_back(std::stod(item));
  if (values.size() != 6)
    throw std::invalid_argument("--region needs 6 numbers xmin,ymin,zmin,xmax,ymax,zmax, got \"" + text + "\"");
  ugs::AxisAlignedBox box;
  box.min = Eigen::Vector3d(values[0], values[1], values[2]);
  box.max = Eigen::Vector3d(values[3], values[4], values[5]);
  return box;
}

// Draws the border between region and non-region pixels in `colour`.
void Outline(const ugs::EvidenceRender& rendered, const float colour[3], ugs::Image* image) {
  const int w = image->width, h = image->height;
  const auto region = [&](int x, int y) { return rendered.label[std::size_t(y) * w + x] == ugs::kLabelRegion; };
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      if (!region(x, y)) continue;
      const bool edge = x == 0 || y == 0 || x == w - 1 || y == h - 1 || !region(x - 1, y) || !region(x + 1, y) ||
                        !region(x, y - 1) || !region(x, y + 1);
      if (!edge) continue;
      for (int c = 0; c < 3; ++c) image->data[(std::size_t(y) * w + x) * 3 + c] = colour[c];
    }
}

// The render tinted by each pixel's label: what the figures compare.
ugs::Image LabelImage(const ugs::EvidenceRender& rendered, const ugs::Image& base) {
  ugs::Image image = base;
  for (std::size_t p = 0; p < rendered.label.size(); ++p) {
    // Indexed by label: neither (grey), region (red), well seen (blue),
    // left out (yellow).
    const float tint[4][3] = {{0.25f, 0.25f, 0.25f}, {1.0f, 0.2f, 0.2f}, {0.2f, 0.6f, 1.0f}, {1.0f, 0.9f, 0.1f}};
    for (int c = 0; c < 3; ++c)
      image.data[3 * p + c] = 0.45f * image.data[3 * p + c] + 0.55f * tint[rendered.label[p]][c];
  }
  return image;
}

// Turbo colour map (Mikhailov 2019), the polynomial fit render_output.cc
// uses for --colormap: t in [0, 1] -> RGB.
void Turbo(double t, float* rgb) {
  const double x = std::clamp(t, 0.0, 1.0);
  const double r = 0.13572138 + x * (4.61539260 + x * (-42.66032258 + x * (132.13108234 + x * (-152.94239396 + x * 59.28637943))));
  const double g = 0.09140261 + x * (2.19418839 + x * (4.84296658 + x * (-14.18503333 + x * (4.27729857 + x * 2.82956604))));
  const double b = 0.10667330 + x * (12.64194608 + x * (-60.58204836 + x * (110.36276771 + x * (-89.90310912 + x * 27.34824973))));
  rgb[0] = float(std::clamp(r, 0.0, 1.0));
  rgb[1] = float(std::clamp(g, 0.0, 1.0));
  rgb[2] = float(std::clamp(b, 0.0, 1.0));
}

// log10 U in false colour between lo and hi (shared by the images compared);
// black where nothing is blended.
ugs::Image LogColormap(const std::vector<float>& u, const ugs::RenderResult& render, double lo, double hi) {
  ugs::Image image(render.width, render.height, 3);
  for (std::size_t p = 0; p < u.size(); ++p)
    if (render.n_contrib[p] > 0 && u[p] > 0) Turbo((std::log10(u[p]) - lo) / (hi - lo), &image.data[3 * p]);
  return image;
}

double Quantile(std::vector<double> values, double q) {
  const std::size_t k = static_cast<std::size_t>(q * (values.size() - 1));
  std::nth_element(values.begin(), values.begin() + k, values.end());
  return values[k];
}

// For one evaluation view: the render, U from the
// experiment's bake and from the control's on one log scale, and the labels.
void WriteFigures(const std::string& folder, const std::string& stem, const std::string& figure_view,
                  const ugs::UncertaintyEvidenceOptions& options, const ugs::UncertaintyEvidence& evidence) {
  std::filesystem::create_directories(folder);
  // The view asked for (set:index), else a query view (a novel view, as the
  // localizer renders) when one qualifies, then the one where the region is
  // largest.
  auto best = std::max_element(
      evidence.views.begin(), evidence.views.end(), [](const ugs::EvidenceView& a, const ugs::EvidenceView& b) {
        return std::make_pair(a.set == "query", a.region_pixels) < std::make_pair(b.set == "query", b.region_pixels);
      });
  if (!figure_view.empty()) {
    best = std::find_if(evidence.views.begin(), evidence.views.end(), [&](const ugs::EvidenceView& v) {
      return v.set + ":" + std::to_string(v.index) == figure_view;
    });
    if (best == evidence.views.end())
      throw std::invalid_argument("--figure-view " + figure_view + " is not one of the evaluation views");
  }
  const ugs::CameraSet& set = best->set == "query" ? evidence.scene.query_views : evidence.scene.training_views;
  const ugs::PosedImage& view = set.images[best->index];
  const ugs::EvidenceRender rendered = ugs::RenderEvidenceView(evidence, view, options);
  // The scale: from the 1st percentile of log10 U over the pixels with
  // geometry, both bakes pooled, to the 99.9th.
  std::vector<ugs::EvidenceRender> renders{rendered};
  if (options.control) renders.push_back(ugs::RenderEvidenceView(evidence, view, options, /*control=*/true));
  std::vector<double> logs;
  for (const ugs::EvidenceRender& r : renders)
    for (std::size_t p = 0; p < r.paper.size(); ++p)
      if (r.render.n_contrib[p] > 0 && r.paper[p] > 0) logs.push_back(std::log10(r.paper[p]));
  const double lo = Quantile(logs, 0.01), hi = Quantile(logs, 0.999);
  const float white[3] = {1, 1, 1};
  const std::string base = (std::filesystem::path(folder) / stem).string();
  ugs::Image render = ugs::RenderResultToImage(rendered.render);
  ugs::WritePng(base + "_labels.png", LabelImage(rendered, render));
  Outline(rendered, white, &render);
  ugs::WritePng(base + "_render.png", render);
  const char* names[2] = {"_u.png", "_u_control.png"};
  for (std::size_t k = 0; k < renders.size(); ++k) {
    ugs::Image u = LogColormap(renders[k].paper, renders[k].render, lo, hi);
    Outline(rendered, white, &u);
    ugs::WritePng(base + names[k], u);
  }
  std::printf("figures: %s view %d; U (paper Eq. 7) colour scale log10 U from %.2f to %.2f -> "
              "%s_{render,labels,u%s}.png\n",
              best->set.c_str(), best->index, lo, hi, base.c_str(), options.control ? ",u_control" : "");
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"ugs-uncertainty-evidence: does the baked uncertainty rise where the map is poorly seen? "
               "(docs/uncertainty.md)"};
  bool small = false;
  std::string region, output, figures, figure_view, cameras_out;
  int views = 0, width = 0, fisher_width = -1, threads = 0, max_grazing = 0;
  double grazing = 0;
  bool mean_block = false, no_control = false;
  app.add_flag("--small", small, "The --small scene (6 cm spacing) at 320 x 240, the bake at 160 px");
  app.add_option("--region", region,
                 "Region box xmin,ymin,zmin,xmax,ymax,zmax in metres (default: the south wall patch; "
                 "--region=-1,... when it starts with a minus)");
  app.add_option("--views", views, "Training views of the scene (default 200)");
  app.add_option("--width", width, "Scene width (the height follows at 4:3)");
  app.add_option("--fisher-width", fisher_width, "Bake render width (default 256; --small 160; 0: the scene's)");
  app.add_option("--output", output, "Likelihood of the bake: rgb (default), depth or rgb+depth");
  app.add_option("--grazing-degrees", grazing, "Largest mean angle to the surface of a kept view (default 20)");
  app.add_option("--max-grazing-views", max_grazing, "Grazing views kept: 1 or 2 (default 2)");
  app.add_flag("--mean-block", mean_block, "Also the trace of the inverse full 3x3 mean block per Gaussian");
  app.add_option("--figure-view", figure_view, "Evaluation view of the figures, as training:N or query:N");
  app.add_flag("--no-control", no_control, "Skip the control bake over every training view");
  app.add_option("--figures", figures, "Write the figure PNGs into this folder");
  app.add_option("--write-cameras", cameras_out, "Write the baked training views as transforms.json here");
  app.add_option("--threads", threads, "Threads (0: all cores)");
  std::string model = "clean", train_views = "all";
  ugs::bench::SceneTrainingOptions training;
  app.add_option("--model", model,
                 "The map measured: clean (the scene's own Gaussians) or trained (a Scaffold-GS map trained from "
                 "renders of the scene, as ugs-map train trains one)")
      ->check(CLI::IsMember({"clean", "trained"}))
      ->capture_default_str();
  app.add_option("--train-views", train_views,
                 "--model trained: train on all training views, or on the baked ones only (the region then "
                 "trained from its one or two grazing views too)")
      ->check(CLI::IsMember({"all", "baked"}))
      ->capture_default_str();
  app.add_option("--train-iterations", training.iterations, "--model trained: iterations")->capture_default_str();
  app.add_option("--train-random-points", training.random_points,
                 "--model trained: points uniform in the room added to the triangulated ones")
      ->capture_default_str();
  double min_region = -1;
  app.add_option("--min-region-fraction", min_region,
                 "Evaluate a view when the region covers at least this fraction of it (default 0.02; --model "
                 "trained 0.005: its neural Gaussians that no baked view informs leave many pixels out)");
  std::string map_in, map_out;
  app.add_option("--map", map_in,
                 "--model trained: measure this Scaffold-GS map file (one --save-map wrote for the same scene "
                 "options) instead of training");
  app.add_option("--save-map", map_out, "--model trained: also write the trained map to this file (.vdb)");
  CLI11_PARSE(app, argc, argv);

  try {
    ugs::UncertaintyEvidenceOptions options =
        small ? ugs::UncertaintyEvidenceOptions::Small() : ugs::UncertaintyEvidenceOptions();
    if (!region.empty()) {
      options.region.name = "custom";
      options.region.box = ParseBox(region);
    }
    if (views > 0) options.scene.num_training_views = views;
    if (width > 0) {
      options.scene.width = width;
      options.scene.height = (width * 3 + 2) / 4;
    }
    if (fisher_width >= 0) options.fisher_width = fisher_width;
    if (!output.empty()) options.output = output;
    if (grazing > 0) options.grazing_degrees = grazing;
    if (max_grazing > 0) options.max_grazing_views = max_grazing;
    options.mean_block = mean_block;
    if (min_region < 0 && model == "trained") min_region = 0.005;
    if (min_region >= 0) options.min_region_fraction = min_region;
    options.control = !no_control;
    options.num_threads = threads;
    options.scene.num_threads = threads;
    if (model == "trained") {
      training.num_threads = threads;
      options.build_map = [&](const ugs::SynthScene& scene, const std::vector<int>& baked) {
        if (!map_in.empty()) {
          ugs::UncertaintyMap read = ugs::ReadMapFile(map_in);
          auto* scaffold = std::get_if<ugs::ScaffoldGsModel>(&read.model);
          if (!scaffold) throw std::invalid_argument(map_in + ": --map needs a Scaffold-GS map");
          std::printf("map measured: %s\n", map_in.c_str());
          return std::move(*scaffold);
        }
        std::vector<ugs::PosedImage> views;
        if (train_views == "baked")
          for (int v : baked) views.push_back(scene.training_views.images[v]);
        else
          views = scene.training_views.images;
        ugs::bench::SceneTrainingReport report;
        ugs::ScaffoldGsModel map = ugs::bench::TrainOnSceneRenders(scene, options.scene, views, training, &report);
        std::printf("trained on %zu views (%s); %d random points added; ", views.size(), train_views.c_str(),
                    training.random_points);
        ugs::bench::PrintSceneTrainingReport(report);
        if (!map_out.empty()) {
          ugs::UncertaintyMap written;
          written.model = map;
          ugs::WriteMapFile(map_out, written);
        }
        return map;
      };
    } else if (!map_in.empty() || !map_out.empty()) {
      throw std::invalid_argument("--map and --save-map go with --model trained");
    }
    const ugs::UncertaintyEvidence evidence =
        ugs::RunUncertaintyEvidence(options, [](const std::string& line) { std::cerr << line << "\n"; });
    std::cout << ugs::DescribeUncertaintyEvidence(options, evidence) << std::endl;
    if (!figures.empty()) WriteFigures(figures, "uncertainty_" + options.region.name + (model == "trained" ? "_trained" : ""), figure_view, options, evidence);
    if (!cameras_out.empty()) {
      const std::filesystem::path parent = std::filesystem::path(cameras_out).parent_path();
      if (!parent.empty()) std::filesystem::create_directories(parent);
      ugs::CameraSet baked;
      for (int v : evidence.baked_views) baked.images.push_back(evidence.scene.training_views.images[v]);
      ugs::WriteTransformsJson(cameras_out, baked);
    }
  } catch (const std::exception& e) {
    std::cerr << "ugs-uncertainty-evidence: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
