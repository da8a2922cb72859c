#include "eval_command.h"

#include <exception>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "ugs/eval/pose_eval.h"
#include "ugs/formats/error.h"
#include "ugs/formats/queries.h"
#include "ugs/formats/results.h"

namespace ugs {
namespace {

struct EvalCommandOptions {
  std::string results_path;
  std::string queries_path;
  std::string json_path;
  std::vector<std::string> compare_paths;
  double units_per_metre = 1.0;
  std::string recall;  // empty: DefaultRecallThresholds()
};

// The world scaled by 1 / units_per_metre (camera centres, hence every
// cam_from_world translation, and the covariances' centre blocks): errors
// and thresholds then read in metres.
void ScaleWorld(double units_per_metre, QuerySet* queries) {
  for (Query& q : queries->queries) {
    if (q.ground_truth) q.ground_truth->translation /= units_per_metre;
    for (PosePrior& p : q.priors) p.cam_from_world.translation /= units_per_metre;
  }
}
void ScaleWorld(double units_per_metre, ResultSet* results) {
  Eigen::Matrix<double, 6, 1> scale;
  scale << 1, 1, 1, 1 / units_per_metre, 1 / units_per_metre, 1 / units_per_metre;
  for (QueryResult& r : results->results) {
    r.cam_from_world.translation /= units_per_metre;
    // The camera centre's block is in world units too.
    if (r.covariance) *r.covariance = scale.asDiagonal() * *r.covariance * scale.asDiagonal();
  }
}

// A column label: the run's config, or the file's stem when that is empty or
// already taken.
std::string Label(const ResultSet& results, const std::string& path, std::set<std::string>* taken) {
  std::string label = results.config.empty() ? std::filesystem::path(path).stem().string() : results.config;
  if (taken->count(label)) label += " (" + std::filesystem::path(path).filename().string() + ")";
  taken->insert(label);
  return label;
}

void WriteText(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) throw FormatError(path, "file", "cannot be opened for writing");
  out << text << '\n';
  out.close();
  if (!out) throw FormatError(path, "file", "write failed");
}

void Run(const EvalCommandOptions& options) {
  if (!(options.units_per_metre > 0) || !std::isfinite(options.units_per_metre))
    throw std::invalid_argument("--units-per-metre must be positive and finite, got " +
                                std::to_string(options.units_per_metre));
  const std::vector<RecallThreshold> thresholds =
      options.recall.empty() ? DefaultRecallThresholds() : ParseRecallThresholds(options.recall);
  QuerySet queries = ReadQueries(options.queries_path);
  ScaleWorld(options.units_per_metre, &queries);
  std::vector<std::string> paths = {options.results_path};
  paths.insert(paths.end(), options.compare_paths.begin(), options.compare_paths.end());
  std::vector<std::pair<std::string, EvalReport>> labelled;
  std::set<std::string> taken;
  for (const std::string& path : paths) {
    ResultSet results = ReadResults(path);
    ScaleWorld(options.units_per_metre, &results);
    labelled.emplace_back(Label(results, path, &taken), Evaluate(queries, results, thresholds));
  }
  std::string json;
  if (labelled.size() == 1) {
    std::cout << FormatEvalTable(labelled.front().second);
    json = EvalReportJson(labelled.front().second);
  } else {
    nlohmann::ordered_json reports = nlohmann::ordered_json::array();
    for (std::size_t i = 0; i < labelled.size(); ++i) {
      std::cout << "== " << labelled[i].first << " (" << paths[i] << ")\n" << FormatEvalTable(labelled[i].second) << "\n";
      reports.push_back({{"label", labelled[i].first},
                         {"results", paths[i]},
                         {"report", nlohmann::ordered_json::parse(EvalReportJson(labelled[i].second))}});
    }
    std::cout << "== side by side\n" << FormatSideBySide(labelled);
    json = nlohmann::ordered_json{{"format", "ugs-eval-compare"}, {"version", 1}, {"reports", std::move(reports)}}
               .dump(2);
  }
  if (options.json_path.empty()) {
    std::cout << "\n" << json << std::endl;
  } else {
    WriteText(options.json_path, json);
    std::cout << "\nwrote " << options.json_path << std::endl;
  }
}

}  // namespace

void AddEvalSubcommand(CLI::App& app) {
  auto options = std::make_shared<EvalCommandOptions>();
  CLI::App* eval = app.add_subcommand(
      "eval", "Evaluate localization results (R.json) against the ground truth of a query set (Q.json)");
  eval->add_option("--results", options->results_path, "R.json written by the localizer")->required();
  eval->add_option("--queries", options->queries_path, "Q.json with ground truth")->required();
  eval->add_option("--json", options->json_path, "write the JSON report here instead of stdout");
  eval->add_option("--compare", options->compare_paths, "more R.json files, shown side by side")->expected(1, -1);
  eval->add_option("--units-per-metre", options->units_per_metre,
                   "Map units per metre: translation errors and recall thresholds are reported in metres, the map's "
                   "units divided by this")
      ->capture_default_str();
  eval->add_option("--recall", options->recall,
                   "Recall thresholds, comma-separated (default 10cm/5deg,5cm/5deg,2cm/2deg,1cm/1deg)");
  eval->callback([options]() {
    try {
      Run(*options);
    } catch (const std::exception& e) {
      throw CLI::RuntimeError(e.what(), 1);
    }
    throw CLI::Success();
  });
}

}  // namespace ugs
