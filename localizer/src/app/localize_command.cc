#include "localize_command.h"

#include <chrono>
#include <fstream>
#include <cstdio>
#include <iomanip>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "ugs/formats/queries.h"
#include "ugs/formats/results.h"
#include "ugs/localize/opencv_threads.h"
#include "ugs/localizer.h"
#include "ugs/match/features.h"

namespace ugs {

void AddLocalizeOptions(CLI::App* app, LocalizeCommandOptions* o) {
  app->add_option("--map", o->map_path, "Map: a baked map file (ugs-map bake) or a splat file (flat uncertainty)");
  app->add_option("--queries", o->queries_path, "Q.json: queries with images, cameras and priors (docs/queries.md)");
  app->add_option("--out", o->out_path, "R.json to write");
  app->add_option("--out-txt", o->out_txt_path, "Also write the benchmark text format: name qw qx qy qz tx ty tz");
  app->add_option("--trace", o->trace_path,
                  "Also write every particle of every iteration (start and refined pose, matches, inliers, "
                  "score, weight, failure) as JSON, for diagnostics");
  std::string names;
  for (const std::string& n : LocalizeConfigNames()) names += (names.empty() ? "" : ", ") + n;
  app->add_option("--config", o->config, "Named configuration: " + names)->capture_default_str();
  app->add_option("--particles", o->particles, "Particles in every iteration (0: the config's: default 8, then 2 at 512 px)");
  app->add_option("--iterations", o->iterations, "Iterations (0: the config's; gscpr-iter: its k)");
  app->add_option("--seed", o->seed, "Seed of every random choice")->capture_default_str();
  app->add_option("--threads", o->threads, "Threads (0: all cores)")->capture_default_str();
  app->add_option("--feature", o->feature, "Features: rootsift, sift, orb, akaze")->capture_default_str();
  app->add_option("--uncertainty", o->uncertainty, "Uncertainty compositing: paper (Eq. 7) or released")
      ->capture_default_str();
  app->add_option("--photometric", o->photometric,
                  "Photometric fallback where matching falls short: config (the config's choice), on, off")
      ->capture_default_str();
  app->add_option("--retrieval", o->retrieval,
                  "The map's retrieval index (docs/retrieval.md): config (the config's choice), on (queries without "
                  "a prior, and priors that end without ok, retried from the nearest views), off (neither)")
      ->capture_default_str();
  app->add_option("--retrieval-top-k", o->retrieval_top_k, "Retrieved views per query (0: the config's, 5)");
  app->add_option("--appearance", o->appearance,
                  "Map each render to the photo's exposure and white balance before: config (the config's "
                  "choice), none, match (matching), score (the SSIM score), both")
      ->capture_default_str();
  app->add_option("--appearance-embedding", o->appearance_embedding,
                  "Scaffold-GS maps with a per-photo appearance embedding: the row the renders use: config, mean, "
                  "best-at-prior (the row whose render at the prior matches the photo best)")
      ->capture_default_str();
  app->add_option("--beta", o->beta,
                  "The uncertainty-guided PnP's beta: weights exp(-beta Ubar) (negative: the config's; 0 is "
                  "--no-uncertainty-weights)");
  app->add_option("--min-alpha", o->min_alpha,
                  "Lift only render pixels whose accumulated alpha reaches this (negative: the config's, 0.5)");
  app->add_option("--max-depth-disagreement", o->max_depth_disagreement,
                  "Lift only render pixels whose expected and median depths differ by at most this fraction "
                  "(negative: the config's; 0: no gate)");
  app->add_flag("--no-uncertainty-weights", o->no_uncertainty_weights,
                "Ablation: the PnP-RANSAC without uncertainty (beta = 0, uniform weights)");
  app->add_flag("--no-monte-carlo", o->no_monte_carlo,
                "Ablation: one particle and one iteration (the config's last) instead of the particle refinement");
  app->add_flag("--no-verify", o->no_verify,
                "Ablation: return poses without ok evidence unverified (not checked against the prior's support)");
  app->add_option("--units-per-metre", o->units_per_metre,
                  "Map units per metre: the configs' distances (perturbation ranges, the ok bound on the centre's "
                  "sigma, the photometric search) are metres; for a map in other units (COLMAP's), give its scale")
      ->capture_default_str();
  app->add_flag("--quiet", o->quiet, "No per-query progress lines");
}

namespace {

double StageMs(const LocalizeResult& r, const std::string& stage) {
  for (const StageTime& s : r.stage_times)
    if (s.stage == stage) return s.ms;
  return 0;
}

nlohmann::json PoseJson(const Rigid3d& cam_from_world) {
  const Eigen::Quaterniond& q = cam_from_world.rotation;
  const Eigen::Vector3d& t = cam_from_world.translation;
  return {{"qvec", {q.w(), q.x(), q.y(), q.z()}}, {"tvec", {t.x(), t.y(), t.z()}}};
}

nlohmann::json TraceJson(const std::string& name, const LocalizeResult& r) {
  nlohmann::json particles = nlohmann::json::array();
  for (const ParticleTrace& p : r.particles)
    particles.push_back({{"iteration", p.iteration},
                         {"particle", p.particle},
                         {"prior_index", p.prior_index},
                         {"start_cam_from_world", PoseJson(p.start_cam_from_world)},
                         {"refined_cam_from_world", PoseJson(p.refined_cam_from_world)},
                         {"solved", p.solved},
                         {"failure", p.failure},
                         {"num_matches", p.num_matches},
                         {"num_lifted", p.num_lifted},
                         {"num_inliers", p.num_inliers},
                         {"score", p.score},
                         {"weight", p.weight}});
  return {{"name", name}, {"status", QueryStatusName(r.status)}, {"reason", r.reason}, {"particles", particles}};
}

// Opened before the run, so that a bad path fails in a second, not after it.
std::ofstream OpenTrace(const std::string& path) {
  std::ofstream out;
  if (path.empty()) return out;
  out.open(path);
  if (!out) throw std::runtime_error(path + ": cannot open the --trace file for writing");
  return out;
}

// The config's name and every flag that changed it, as R.json's `config`
// (the eval's column label): "default appearance=match no-monte-carlo".
std::string ConfigLabel(const LocalizeCommandOptions& o) {
  std::string label = o.config;
  if (o.particles > 0) label += " particles=" + std::to_string(o.particles);
  if (o.iterations > 0) label += " iterations=" + std::to_string(o.iterations);
  if (o.uncertainty != "paper") label += " uncertainty=" + o.uncertainty;
  if (o.photometric != "config") label += " photometric=" + o.photometric;
  if (o.retrieval != "config") label += " retrieval=" + o.retrieval;
  if (o.retrieval_top_k > 0) label += " retrieval-top-k=" + std::to_string(o.retrieval_top_k);
  if (o.appearance != "config") label += " appearance=" + o.appearance;
  if (o.appearance_embedding != "config") label += " appearance-embedding=" + o.appearance_embedding;
  const auto number = [](double value) {
    std::ostringstream text;
    text << value;
    return text.str();
  };
  if (o.beta >= 0) label += " beta=" + number(o.beta);
  if (o.min_alpha >= 0) label += " min-alpha=" + number(o.min_alpha);
  if (o.max_depth_disagreement >= 0) label += " max-depth-disagreement=" + number(o.max_depth_disagreement);
  if (o.no_uncertainty_weights) label += " no-uncertainty-weights";
  if (o.no_monte_carlo) label += " no-monte-carlo";
  if (o.no_verify) label += " no-verify";
  return label;
}

}  // namespace

int RunLocalizeCommand(const LocalizeCommandOptions& o) {
  if (o.map_path.empty() || o.queries_path.empty() || o.out_path.empty())
    throw std::invalid_argument("--map, --queries and --out are required (see --help)");
  // --threads bounds OpenCV's loops too (undistortion, resizing, SIFT).
  RouteOpenCvThreadsToCallerArena();
  LocalizeOptions options = NamedLocalizeConfig(o.config, o.iterations);
  if (o.particles > 0) SetParticles(o.particles, &options);
  if (o.particles < 0) throw std::invalid_argument("--particles must be >= 0, got " + std::to_string(o.particles));
  options.seed = o.seed;
  options.num_threads = o.threads;
  options.uncertainty_composite = ParseUncertaintyComposite(o.uncertainty);
  if (o.appearance != "config") options.appearance_use = ParseAppearanceUse(o.appearance);
  if (o.appearance_embedding != "config")
    options.appearance_embedding = ParseAppearanceEmbedding(o.appearance_embedding);
  if (o.beta >= 0) options.upnp.beta = o.beta;
  if (o.min_alpha >= 0) options.lifting.min_alpha = o.min_alpha;
  if (o.max_depth_disagreement >= 0) options.lifting.max_depth_disagreement = o.max_depth_disagreement;
  if (o.no_uncertainty_weights) DisableUncertaintyWeights(&options);
  if (o.no_monte_carlo) DisableMonteCarloRefinement(&options);
  if (o.no_verify) options.verify_low_confidence = false;
  if (o.retrieval == "on" || o.retrieval == "off") {
    options.retrieve_without_prior = options.retrieve_when_prior_fails = o.retrieval == "on";
  } else if (o.retrieval != "config") {
    throw std::invalid_argument("--retrieval must be config, on or off, got \"" + o.retrieval + "\"");
  }
  if (o.retrieval_top_k < 0)
    throw std::invalid_argument("--retrieval-top-k must be >= 0, got " + std::to_string(o.retrieval_top_k));
  if (o.retrieval_top_k > 0) options.retrieval_top_k = o.retrieval_top_k;
  ScaleDistancesToMapUnits(o.units_per_metre, &options);
  if (std::string e = options.Validate(); !e.empty()) throw std::invalid_argument(e);
  FeatureOptions features;
  features.type = ParseFeatureType(o.feature);

  if (o.photometric == "on") options.photometric_fallback = true;
  else if (o.photometric == "off") options.photometric_fallback = false;
  else if (o.photometric != "config")
    throw std::invalid_argument("--photometric must be config, on or off, got \"" + o.photometric + "\"");

  const QuerySet queries = ReadQueries(o.queries_path);
  std::ofstream trace_file = OpenTrace(o.trace_path);
  const auto start = std::chrono::steady_clock::now();
  const Localizer localizer =
      Localizer::FromFile(o.map_path, std::shared_ptr<const Matcher>(MakeFeatureMatcher(features, {})));
  if (!o.quiet)
    std::cerr << "ugs-loc: map " << o.map_path << ": " << DescribeSplatModel(localizer.model()) << ", "
              << (localizer.has_uncertainty() ? "baked uncertainty" : "no uncertainty (flat)") << "; config "
              << o.config << ", " << queries.queries.size() << " queries" << std::endl;

  ResultSet results;
  results.config = ConfigLabel(o);
  results.map = o.map_path;
  results.seed = o.seed;
  results.threads = o.threads;
  int counts[3] = {0, 0, 0};
  nlohmann::json trace = {{"format", "ugs-trace"}, {"version", 1}, {"queries", nlohmann::json::array()}};
  for (std::size_t q = 0; q < queries.queries.size(); ++q) {
    const Query& query = queries.queries[q];
    // An unreadable image fails this query, not the run.
    const LocalizeResult r = LocalizeQuery(localizer, query, options);
    results.results.push_back(ToQueryResult(query.name, r));
    if (!o.trace_path.empty()) trace["queries"].push_back(TraceJson(query.name, r));
    ++counts[int(r.status)];
    if (!o.quiet) {
      std::ostringstream line;
      line << "[" << q + 1 << "/" << queries.queries.size() << "] " << query.name << ": "
           << QueryStatusName(r.status) << ", " << r.num_inliers << " inliers, " << std::fixed
           << std::setprecision(2) << StageMs(r, "total") / 1000.0 << " s";
      if (!r.retrieved_view_name.empty()) line << ", from retrieved view " << r.retrieved_view_name;
      if (!r.reason.empty()) line << " (" << r.reason << ")";
      std::cerr << line.str() << std::endl;
    }
  }
  results.total_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  WriteResults(o.out_path, results);
  if (!o.out_txt_path.empty()) WriteBenchmarkTxt(o.out_txt_path, results);
  if (trace_file.is_open()) {
    trace_file << trace.dump(1) << "\n";
    if (!trace_file) throw std::runtime_error(o.trace_path + ": cannot write the --trace file");
  }
  std::cout << "ugs-loc: " << results.results.size() << " queries in " << std::fixed << std::setprecision(1)
            << results.total_seconds << " s: " << counts[int(QueryStatus::kOk)] << " ok, "
            << counts[int(QueryStatus::kLowConfidence)] << " low_confidence, " << counts[int(QueryStatus::kFailed)]
            << " failed -> " << o.out_path << std::endl;
  return 0;
}

}  // namespace ugs
