// ugs-bench-localize: the localizer on the built-in scene, end to end and in
// one process, every configuration side by side on the same priors.
//
// The scene is synthesised, its imperfect map baked with its training views
// (Fisher information at 256 px, the bake's default parameters), and each
// query photo (a render of the clean map) is localized against the imperfect
// map from priors drawn from a real estimator's errors (../shared/data/priors;
// without the data: a synthetic distribution, said so in the output).
// Prints, per configuration, the eval table columns side by side, and the
// per-stage time breakdown (docs/benchmarks.md).
//
// --model scaffold: the same queries against a Scaffold-GS map of the scene:
// the imperfect map distilled into a Scaffold-GS model at the training views
// (ugs-map distill's fitter), baked with the Scaffold-GS Fisher over the same
// views; every particle's render decodes the anchors its pose sees. Then each
// query once more against the same map exported to explicit Gaussians at the
// query's pose (decoded there, uncertainty carried per element), so that the
// cost of decoding per render shows as a ratio of query times.
//
// The map carries a retrieval index of renders of itself at the training
// poses, as `ugs-map bake` builds one for a map without photos
// (docs/retrieval.md; --no-index: none). --without-priors also runs each
// configuration with no prior at all (retrieval only). With the index, the
// default's retry of failed priors from retrieval is measured against the
// default without it ("no-rescue") on the queries whose prior alone ends ok.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <sstream>

#include "bench_util.h"
#include "scene_training.h"
#include "ugs/eval/pose_eval.h"
#include "ugs/query_sets/prior_catalog.h"
#include "ugs/query_sets/prior_errors.h"
#include "ugs/localize/particles.h"
#include "ugs/localizer.h"
#include "ugs/gradients/fisher.h"
#include "ugs/gradients/scaffold_fisher.h"
#include "ugs/mapper/bake.h"
#include "ugs/mapper/retrieval_bake.h"
#include "ugs/render/render_output.h"
#include "ugs/retrieval/retrieval.h"
#include "ugs/mapper/scaffold_distill.h"
#include "ugs/render/rasterizer.h"
#include "ugs/mapper/synth_scene.h"
#include "ugs/render/view_gaussians.h"

namespace {

using Clock = std::chrono::steady_clock;
double Seconds(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

struct Query {
  std::string name;
  ugs::Image photo;
  ugs::Rigid3d truth;
  std::vector<ugs::Rigid3d> priors;
};

struct Variant {
  std::string label;
  ugs::LocalizeOptions options;
  bool without_prior = false;  // the query is given no prior (retrieval only)
};

// A retrieval index with the bake's defaults: of renders of the map at the
// training poses (what `ugs-map bake` builds for a map without photos), or
// of the training photos (renders of the clean scene, as `ugs-map synth`
// writes them and `ugs-map bake` indexes them).
void AddRetrievalIndex(const ugs::SynthScene& scene, const ugs::SynthSceneOptions& scene_options,
                       const std::string& source, ugs::UncertaintyMap* map) {
  const auto t0 = Clock::now();
  const std::vector<ugs::PosedImage>& training_views = scene.training_views.images;
  ugs::RetrievalBakeOptions options;
  options.source = "renders";
  if (source == "renders") {
    map->retrieval = ugs::BuildMapRetrievalIndex(map->model, training_views, options);
  } else {
    std::vector<ugs::IndexedView> views;
    for (const ugs::PosedImage& p : training_views) views.push_back({p.name, p.camera, p.cam_from_world});
    const ugs::RenderOptions render = ugs::SynthRenderOptions(scene_options);
    const auto photo = [&](std::size_t i) {
      const ugs::PosedImage& p = training_views[i];
      return ugs::RenderResultToImage(ugs::Render(scene.clean, p.camera, p.cam_from_world, render));
    };
    map->retrieval = ugs::BuildRetrievalIndex(views, photo, "photos", options.vlad);
  }
  std::printf("retrieval index: %zu views (%s), %d words, %d px, %.1f s, %.0f KB\n", map->retrieval.views.size(),
              map->retrieval.source.c_str(), map->retrieval.num_words, map->retrieval.working_width, Seconds(t0),
              map->retrieval.stored_bytes() / 1e3);
}

// The median baked uncertainty of the elements (Gaussians, or neural
// Gaussians by their centres) in the poorly seen region against the rest,
// over the elements some view constrains (seen).
void PrintRegionContrast(const ugs::UncertaintyMap& map, const ugs::SceneRegion& region,
                         const std::vector<uint8_t>& seen) {
  std::vector<double> inside, outside;
  const auto centre = [&](std::size_t e) -> Eigen::Vector3d {
    if (const auto* cloud = std::get_if<ugs::GaussianCloud>(&map.model))
      return Eigen::Vector3d(cloud->means[3 * e], cloud->means[3 * e + 1], cloud->means[3 * e + 2]);
    const std::array<double, 3> x = std::get<ugs::ScaffoldGsModel>(map.model).NeuralGaussianCentre(e);
    return Eigen::Vector3d(x[0], x[1], x[2]);
  };
  for (std::size_t e = 0; e < map.uncertainty.size(); ++e)
    if (seen[e]) (region.box.Contains(centre(e)) ? inside : outside).push_back(map.uncertainty[e]);
  const auto median = [](std::vector<double> v) {
    std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
    return v.empty() ? NAN : v[v.size() / 2];
  };
  std::printf("baked uncertainty, median over the constrained elements: %.4g in the poorly seen region (%s, %zu), "
              "%.4g elsewhere (%zu): %.1fx\n",
              median(inside), region.name.c_str(), inside.size(), median(outside), outside.size(),
              median(inside) / median(outside));
}

// The imperfect map as explicit Gaussians, baked as `ugs-map bake` does.
ugs::UncertaintyMap BakedExplicitMap(const ugs::SynthScene& scene, const std::vector<ugs::PosedImage>& views,
                                     const ugs::BakeOptions& bake, int threads) {
  ugs::FisherOptions fisher_options;
  fisher_options.output = ugs::ParseFisherOutput(bake.output);
  fisher_options.render.num_threads = threads;
  const ugs::FisherDiagonal fisher = ugs::AccumulateFisher(scene.imperfect, views, fisher_options);
  ugs::UncertaintyMap map;
  map.model = scene.imperfect;
  ugs::ReduceFisher(fisher, {"mean"}, bake.lambda, &map.uncertainty, &map.information);
  std::vector<uint8_t> seen(map.uncertainty.size());
  for (std::size_t i = 0; i < seen.size(); ++i) seen[i] = map.information[i] > 0;
  PrintRegionContrast(map, scene.poorly_seen, seen);
  return map;
}

// Bakes a Scaffold-GS map with the Scaffold-GS Fisher (offsets and features,
// the bake's default) and prints the region contrast.
void BakeScaffold(const ugs::SynthScene& scene, const std::vector<ugs::PosedImage>& views,
                  const ugs::BakeOptions& bake, int threads, ugs::UncertaintyMap* out) {
  ugs::UncertaintyMap& map = *out;
  const ugs::ScaffoldGsModel& model = std::get<ugs::ScaffoldGsModel>(map.model);
  const auto t0 = Clock::now();
  ugs::ScaffoldFisherOptions fisher_options;
  fisher_options.output = ugs::ParseFisherOutput(bake.output);
  fisher_options.render.num_threads = threads;
  fisher_options.decode = ugs::DecodeOptionsFor(fisher_options.render);
  const ugs::ScaffoldFisherDiagonal fisher = ugs::AccumulateScaffoldFisher(model, views, fisher_options);
  ugs::ReduceScaffoldFisher(fisher, {"offset", "feature"}, bake.lambda, &map.uncertainty, &map.information);
  std::printf("scaffold bake: %zu views at %d px, %.1f s, %.0f %% of the visible neural Gaussians kept\n",
              views.size(), bake.width, Seconds(t0), 100 * fisher.mean_kept_fraction);
  // Constrained: kept and blended somewhere (its offset has information).
  std::vector<uint8_t> seen(map.uncertainty.size());
  for (std::size_t e = 0; e < seen.size(); ++e)
    seen[e] = fisher.offsets[3 * e] > 0 || fisher.offsets[3 * e + 1] > 0 || fisher.offsets[3 * e + 2] > 0;
  PrintRegionContrast(map, scene.poorly_seen, seen);
}

// The imperfect map distilled into Scaffold-GS at the training views, baked
// with the Scaffold-GS Fisher (offsets and features, the bake's default).
ugs::UncertaintyMap BakedScaffoldMap(const ugs::SynthScene& scene, const ugs::SynthSceneOptions& scene_options,
                                     const std::vector<ugs::PosedImage>& views, const ugs::BakeOptions& bake,
                                     int threads) {
  auto t0 = Clock::now();
  ugs::ScaffoldDistillOptions distill;
  distill.num_threads = threads;
  distill.render = ugs::SynthRenderOptions(scene_options);
  distill.render.num_threads = threads;
  distill.evaluation_stride = 0;
  ugs::ScaffoldDistillReport report;
  ugs::UncertaintyMap map;
  map.model = ugs::DistillScaffold(scene.imperfect, scene.training_views.images, distill, &report);
  const ugs::ScaffoldGsModel& model = std::get<ugs::ScaffoldGsModel>(map.model);
  const ugs::ScaffoldRenderComparison query_psnr =
      ugs::EvaluateScaffoldRenders(model, scene.imperfect, scene.query_views.images, distill.render);
  std::printf("distill: %zu anchors x %d offsets (%.2f members each), %d iterations, %.1f s; renders against the "
              "imperfect map at the query views: %.1f dB (min %.1f)\n",
              model.num_anchors(), model.config.n_offsets, report.mean_members, report.iterations, Seconds(t0),
              query_psnr.psnr_mean, query_psnr.psnr_min);
  BakeScaffold(scene, views, bake, threads, &map);
  return map;
}

// A Scaffold-GS map trained from the scene's training photos (renders of its
// clean map, tools/scene_training.h), then baked as the distilled one.
ugs::UncertaintyMap TrainedScaffoldMap(const ugs::SynthScene& scene, const ugs::SynthSceneOptions& scene_options,
                                       const std::vector<ugs::PosedImage>& views, const ugs::BakeOptions& bake,
                                       int threads, int iterations, int random_points, uint64_t seed) {
  ugs::bench::SceneTrainingOptions training;
  training.iterations = iterations;
  training.random_points = random_points;
  training.random_points_seed = seed;
  training.num_threads = threads;
  ugs::bench::SceneTrainingReport report;
  ugs::UncertaintyMap map;
  map.model = ugs::bench::TrainOnSceneRenders(scene, scene_options, scene.training_views.images, training, &report);
  std::printf("%d random points added; ", random_points);
  ugs::bench::PrintSceneTrainingReport(report);
  BakeScaffold(scene, views, bake, threads, &map);
  return map;
}

// Per variant, how many final poses descend from a retrieved view (the
// eval's counts); and the rescue's cost to the queries that need none: the
// default's time against no-rescue's on the queries no-rescue ends ok.
void PrintRetrievalSummary(const std::vector<std::pair<std::string, ugs::EvalReport>>& reports,
                           const std::vector<ugs::ResultSet>& results,
                           const std::vector<std::vector<double>>& seconds) {
  std::printf("poses from a retrieved view:");
  for (const auto& [label, report] : reports)
    std::printf(" %s %zu (%zu ok)", label.c_str(), report.counts.from_retrieved_view,
                report.counts.ok_from_retrieved_view);
  std::printf("\n");
  const auto find = [&](const std::string& label) -> int {
    for (std::size_t v = 0; v < reports.size(); ++v)
      if (reports[v].first == label) return int(v);
    return -1;
  };
  const int with = find("default"), without = find("no-rescue");
  if (with < 0 || without < 0) return;
  double t_with = 0, t_without = 0;
  int n = 0;
  for (std::size_t i = 0; i < results[without].results.size(); ++i) {
    if (results[without].results[i].status != ugs::QueryStatus::kOk) continue;
    t_with += seconds[with][i];
    t_without += seconds[without][i];
    ++n;
  }
  std::printf("the rescue's cost to the %d queries whose prior alone ends ok: default %.3f s per query, no-rescue "
              "%.3f s: ratio %.3f (target <= 1.05)\n",
              n, t_with / std::max(n, 1), t_without / std::max(n, 1), t_with / std::max(t_without, 1e-12));
}

std::vector<std::string> Split(const std::string& text) {
  std::vector<std::string> out;
  std::stringstream s(text);
  std::string item;
  while (std::getline(s, item, ','))
    if (!item.empty()) out.push_back(item);
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"ugs-bench-localize: every localizer configuration on the built-in scene, side by side"};
  bool small = false, ablation = false, particle_sweep = false, uniform_uncertainty = false, verbose = false;
  int draws = 5, threads = 0, max_queries = 0;
  uint64_t seed = 1;
  double scale = 1.0;
  std::string errors_from = "dfnet/7Scenes_pgt";
  std::string configs = "gscpr,gscpr-iter,default";
  std::string model = "gaussians";
  app.add_flag("--small", small, "The small scene (24k Gaussians, 320x240) instead of the default (213k, 640x480)");
  app.add_option("--errors-from", errors_from, "Prior errors: ESTIMATOR/DATASET[/SCENE] of ../shared/data/priors")
      ->capture_default_str();
  app.add_option("--scale", scale, "Scale of the drawn translation errors")->capture_default_str();
  app.add_option("--draws", draws, "Priors drawn per query view (each a separate query)")->capture_default_str();
  app.add_option("--configs", configs, "Comma-separated named configurations")->capture_default_str();
  app.add_flag("--ablation", ablation,
               "Also the module ablation (UPnP at the paper's beta 2): neither, UPnP only, MCR only, both; and "
               "the default without its photometric fallback and without its low-confidence verification");
  app.add_flag("--particles", particle_sweep, "Also the default with 2, 4, 8 and 16 particles");
  app.add_flag("--flat", uniform_uncertainty, "Localize against the map without its baked uncertainty");
  bool no_index = false, without_priors = false;
  int top_k = 0;
  std::string index_source = "renders";
  app.add_option("--index-source", index_source,
                 "The retrieval index's images: renders (of the map at the training poses) or photos (the "
                 "training photos: renders of the clean scene)")
      ->check(CLI::IsMember({"renders", "photos"}))
      ->capture_default_str();
  app.add_option("--retrieval-top-k", top_k, "Retrieved views per retrieval (0: each configuration's own)")
      ->check(CLI::Range(0, 64));
  app.add_flag("--no-index", no_index, "Bake the map without its retrieval index (no retrieval, no rescue)");
  app.add_flag("--without-priors", without_priors,
               "Also each configuration with no prior: poses from the retrieval index's nearest views only");
  app.add_option("--max-queries", max_queries, "Use only the first N query views (0: all)");
  std::string views_text;
  app.add_option("--views", views_text, "Use only these query views (comma-separated indices, e.g. 17,18,19)");
  app.add_flag("--verbose", verbose, "Also each configuration's eval table (worst queries, failure reasons)");
  app.add_option("--threads", threads, "Threads (0: all cores)");
  app.add_option("--seed", seed, "Seed of the scene, the draws and the localizer")->capture_default_str();
  int train_iterations = 3000;
  app.add_option("--model", model,
                 "The map: gaussians (the imperfect map), scaffold (it distilled into Scaffold-GS) or trained (a "
                 "Scaffold-GS map trained from the training photos, as ugs-map train does)")
      ->check(CLI::IsMember({"gaussians", "scaffold", "trained"}))
      ->capture_default_str();
  app.add_option("--train-iterations", train_iterations, "Iterations of --model trained")->capture_default_str();
  int train_random_points = 0;
  app.add_option("--train-random-points", train_random_points,
                 "--model trained: random points in the room added to the triangulated ones")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  CLI11_PARSE(app, argc, argv);

  ugs::SynthSceneOptions scene_options = small ? ugs::SynthSceneOptions::Small() : ugs::SynthSceneOptions();
  scene_options.seed = seed;
  auto t0 = Clock::now();
  const ugs::SynthScene scene = ugs::MakeSynthScene(scene_options);
  const ugs::PinholeCamera camera = ugs::SynthCamera(scene_options);
  std::printf("scene: %zu Gaussians (imperfect map %zu), %zu training and %zu query views at %dx%d, %.1f s\n",
              scene.clean.size(), scene.imperfect.size(), scene.training_views.images.size(),
              scene.query_views.images.size(), camera.width, camera.height, Seconds(t0));

  // Bake the map with its training views, as `ugs-map bake` does.
  t0 = Clock::now();
  const ugs::BakeOptions bake;
  const std::vector<ugs::PosedImage> views = ugs::FisherViews(scene.training_views.images, bake.width);
  const bool scaffold = model != "gaussians";
  ugs::UncertaintyMap map =
      model == "trained"
          ? TrainedScaffoldMap(scene, scene_options, views, bake, threads, train_iterations, train_random_points, seed)
          : (scaffold ? BakedScaffoldMap(scene, scene_options, views, bake, threads)
                      : BakedExplicitMap(scene, views, bake, threads));
  if (uniform_uncertainty) map.uncertainty.clear();
  if (!scaffold)
    std::printf("bake: %zu views at %d px (output %s), %.1f s%s\n", views.size(), bake.width, bake.output.c_str(),
                Seconds(t0), uniform_uncertainty ? " (not used: --flat)" : "");
  if (!no_index) AddRetrievalIndex(scene, scene_options, index_source, &map);
  const ugs::Localizer localizer(map);

  // The prior error distribution.
  ugs::PriorErrorDistribution errors;
  const std::string priors_dir = ugs::tools::SharedDataDir() + "/priors";
  if (std::filesystem::exists(priors_dir)) {
    errors = ugs::LoadPriorErrorDistribution(priors_dir, errors_from);
  } else {
    std::printf("note: %s is absent; drawing priors from a synthetic log-normal distribution instead\n",
                priors_dir.c_str());
    errors = ugs::SyntheticPriorErrors(0.03, 1.0, 1000, seed);
  }
  const ugs::ErrorStats stats = errors.Stats();
  std::printf("prior errors: %s (%s), %zu errors: median %.1f cm / %.2f deg, p90 %.1f cm / %.2f deg; scale %.3g\n",
              errors.Label().c_str(), ugs::ErrorReferenceName(errors.reference), stats.count,
              100 * stats.median_translation_m, stats.median_rotation_deg, 100 * stats.p90_translation_m,
              stats.p90_rotation_deg, scale);

  // Queries: every query view, `draws` priors each (separate queries).
  std::vector<Query> queries;
  ugs::QuerySet query_set;
  ugs::DrawOptions draw;
  draw.translation_scale = scale;
  draw.seed = seed;
  ugs::Renderer renderer;
  const int num_views = max_queries > 0 ? std::min<int>(max_queries, scene.query_views.images.size())
                                        : int(scene.query_views.images.size());
  std::vector<int> view_indices;
  for (const std::string& item : Split(views_text)) {
    const int v = std::atoi(item.c_str());
    if (v < 0 || v >= num_views || std::to_string(v) != item) {
      std::fprintf(stderr, "--views: '%s' is not a query view index in [0, %d)\n", item.c_str(), num_views);
      return 2;
    }
    view_indices.push_back(v);
  }
  if (view_indices.empty())
    for (int v = 0; v < num_views; ++v) view_indices.push_back(v);
  for (int v : view_indices) {
    const ugs::PosedImage& view = scene.query_views.images[v];
    ugs::RenderResult render;
    renderer.Render(scene.clean, camera, view.cam_from_world, ugs::SynthRenderOptions(scene_options), {}, &render);
    ugs::Image photo(render.width, render.height, 3);
    photo.data = render.rgb;
    for (int k = 0; k < draws; ++k) {
      Query q;
      q.name = view.name + "#" + std::to_string(k);
      q.photo = photo;
      q.truth = view.cam_from_world;
      q.priors = {ugs::DrawPrior(errors, q.truth, v, k, draw).cam_from_world};
      ugs::Query entry;
      entry.name = q.name;
      entry.camera = camera;
      entry.ground_truth = q.truth;
      entry.priors = {{q.priors.front(), errors.Label()}};
      query_set.queries.push_back(entry);
      queries.push_back(std::move(q));
    }
  }

  std::vector<Variant> variants;
  for (const std::string& name : Split(configs)) variants.push_back({name, ugs::NamedLocalizeConfig(name)});
  const auto has_variant = [&](const std::string& label) {
    return std::any_of(variants.begin(), variants.end(), [&](const Variant& v) { return v.label == label; });
  };
  if (!no_index && has_variant("default")) {
    // What the rescue of failed priors costs the queries that need none.
    ugs::LocalizeOptions no_rescue = ugs::NamedLocalizeConfig("default");
    no_rescue.retrieve_when_prior_fails = false;
    variants.push_back({"no-rescue", no_rescue});
  }
  if (without_priors) {
    if (no_index) {
      std::fprintf(stderr, "--without-priors needs the retrieval index (drop --no-index)\n");
      return 2;
    }
    for (const std::string& name : Split(configs))
      variants.push_back({name + ":no-prior", ugs::NamedLocalizeConfig(name), true});
  }
  if (ablation) {
    // On top of the default (ugs/localize/localize_options.h), the
    // uncertainty-guided PnP at the paper's beta.
    ugs::LocalizeOptions both = ugs::NamedLocalizeConfig("default");
    ugs::EnableUncertaintyWeights(&both);
    ugs::LocalizeOptions mcr_only = both;
    ugs::DisableUncertaintyWeights(&mcr_only);
    ugs::LocalizeOptions upnp_only = both;
    ugs::DisableMonteCarloRefinement(&upnp_only);
    ugs::LocalizeOptions neither = upnp_only;
    ugs::DisableUncertaintyWeights(&neither);
    variants.push_back({"neither", neither});
    variants.push_back({"upnp-only", upnp_only});
    variants.push_back({"mcr-only", mcr_only});
    variants.push_back({"both", both});
    // And the default without its photometric fallback (docs/localization.md).
    ugs::LocalizeOptions no_photometric = ugs::NamedLocalizeConfig("default");
    no_photometric.photometric_fallback = false;
    variants.push_back({"no-photometric", no_photometric});
    // And without checking poses short of `ok` against the prior's support.
    ugs::LocalizeOptions no_verify = ugs::NamedLocalizeConfig("default");
    no_verify.verify_low_confidence = false;
    variants.push_back({"no-verify", no_verify});
  }
  if (particle_sweep) {
    for (int m : {2, 4, 8, 16}) {
      ugs::LocalizeOptions o = ugs::NamedLocalizeConfig("default");
      ugs::SetParticles(m, &o);
      variants.push_back({"M=" + std::to_string(m), o});
    }
  }

  std::vector<std::pair<std::string, ugs::EvalReport>> reports;
  std::vector<ugs::ResultSet> all_results;  // per variant, for the rescue's cost
  std::vector<std::vector<double>> query_seconds;  // per variant, per query
  std::printf("\n%zu queries (%zu views x %d draws), %d threads\n", queries.size(), view_indices.size(), draws,
              threads);
  for (Variant& variant : variants) {
    variant.options.seed = seed;
    variant.options.num_threads = threads;
    if (top_k > 0) variant.options.retrieval_top_k = top_k;
    ugs::ResultSet results;
    results.config = variant.label;
    const auto start = Clock::now();
    std::vector<std::pair<std::string, std::vector<double>>> stage_ms;
    std::vector<double> seconds;
    for (std::size_t i = 0; i < queries.size(); ++i) {
      const auto query_start = Clock::now();
      const ugs::LocalizeResult r = localizer.Refine(
          queries[i].photo, camera, variant.without_prior ? std::vector<ugs::Rigid3d>{} : queries[i].priors,
          variant.options);
      seconds.push_back(Seconds(query_start));
      results.results.push_back(ugs::ToQueryResult(queries[i].name, r));
      for (const ugs::StageTime& s : r.stage_times) {
        auto it = std::find_if(stage_ms.begin(), stage_ms.end(), [&](const auto& e) { return e.first == s.stage; });
        if (it == stage_ms.end()) stage_ms.push_back({s.stage, {s.ms}});
        else it->second.push_back(s.ms);
      }
      std::fprintf(stderr, "\r%s: %zu/%zu", variant.label.c_str(), i + 1, queries.size());
    }
    results.total_seconds = Seconds(start);
    std::fprintf(stderr, "\n");
    std::printf("%-12s %.2f s per query; median ms per query:", variant.label.c_str(),
                results.total_seconds / std::max<std::size_t>(queries.size(), 1));
    for (auto& [stage, values] : stage_ms) {
      std::sort(values.begin(), values.end());
      std::printf(" %s %.0f", stage.c_str(), values[values.size() / 2]);
    }
    std::printf("\n");
    reports.emplace_back(variant.label, ugs::Evaluate(query_set, results));
    all_results.push_back(results);
    query_seconds.push_back(std::move(seconds));
    if (verbose) {
      std::printf("%s", ugs::FormatEvalTable(reports.back().second).c_str());
      for (const ugs::QueryResult& r : results.results)
        if (r.status != ugs::QueryStatus::kOk)
          std::printf("  %s: %s: %s\n", r.name.c_str(), ugs::QueryStatusName(r.status), r.reason.c_str());
    }
  }
  std::printf("\n%s\n", ugs::FormatSideBySide(reports).c_str());
  if (!no_index) PrintRetrievalSummary(reports, all_results, query_seconds);
  if (scaffold && !variants.empty()) {
    // The same queries with the first configuration against the map
    // exported to explicit Gaussians at each query's pose.
    const Variant& variant = variants.front();
    double scaffold_seconds = 0, explicit_seconds = 0;
    int same_status = 0;
    ugs::ViewGaussians view;
    for (std::size_t i = 0; i < queries.size(); ++i) {
      auto start = Clock::now();
      const ugs::LocalizeResult a = localizer.Refine(queries[i].photo, camera, queries[i].priors, variant.options);
      scaffold_seconds += Seconds(start);
      view.Update(map.model, camera, queries[i].truth, ugs::DecodeOptionsFor(variant.options.render));
      ugs::UncertaintyMap exported;
      exported.model = view.cloud();
      if (!map.uncertainty.empty()) view.Gather(map.uncertainty, &exported.uncertainty);
      const ugs::Localizer at_pose(std::move(exported));
      start = Clock::now();
      const ugs::LocalizeResult b = at_pose.Refine(queries[i].photo, camera, queries[i].priors, variant.options);
      explicit_seconds += Seconds(start);
      same_status += a.status == b.status;
      std::fprintf(stderr, "\rexplicit at the query pose: %zu/%zu", i + 1, queries.size());
    }
    std::fprintf(stderr, "\n");
    const double n = double(std::max<std::size_t>(queries.size(), 1));
    std::printf("%s on the Scaffold-GS map %.3f s per query; on it exported to explicit Gaussians at the query's "
                "pose %.3f s: ratio %.2f (target <= 1.3); same status on %d of %zu\n",
                variant.label.c_str(), scaffold_seconds / n, explicit_seconds / n, scaffold_seconds / explicit_seconds,
                same_status, queries.size());
  }
  // The ratios the targets are stated in.
  const auto median_t = [&](const std::string& label) -> double {
    for (const auto& [l, r] : reports)
      if (l == label) return r.refined.median_translation_m;
    return NAN;
  };
  const double d = median_t("default");
  if (std::isfinite(d)) {
    for (const std::string base : {"gscpr", "gscpr-iter"}) {
      const double b = median_t(base);
      if (std::isfinite(b) && b > 0)
        std::printf("default vs %s: median translation error %.2f mm vs %.2f mm (%.0f %% lower)\n", base.c_str(),
                    1000 * d, 1000 * b, 100 * (1 - d / b));
    }
  }
  return 0;
}
