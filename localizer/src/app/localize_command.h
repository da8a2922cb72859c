// `ugs-loc --map MAP --queries Q.json --out R.json`: localize every query of
// a query file with the Localizer and write the results (docs/cli.md,
// docs/queries.md).
#pragma once

#include <CLI/CLI.hpp>
#include <cstdint>
#include <string>

namespace ugs {

struct LocalizeCommandOptions {
  std::string map_path;
  std::string queries_path;
  std::string out_path;
  std::string out_txt_path;
  std::string trace_path;  // per-particle diagnostics (JSON); empty: none
  std::string config = "default";
  int particles = 0;   // 0: the config's
  int iterations = 0;  // 0: the config's
  uint64_t seed = 0;
  int threads = 0;
  std::string feature = "rootsift";
  std::string uncertainty = "paper";
  std::string photometric = "config";  // config, on or off
  // config, on (queries without a prior and failed priors), off (neither)
  std::string retrieval = "config";
  int retrieval_top_k = 0;  // 0: the config's
  std::string appearance = "config";   // config, none, match, score or both
  std::string appearance_embedding = "config";  // config, mean or best-at-prior
  double beta = -1;                     // the UPnP's beta; < 0: the config's
  double min_alpha = -1;                // lifting's alpha gate; < 0: the config's
  double max_depth_disagreement = -1;   // lifting's depth-agreement gate; < 0: the config's (0: none)
  bool no_uncertainty_weights = false;  // ablation: beta = 0
  bool no_monte_carlo = false;          // ablation: one particle, the last iteration only
  bool no_verify = false;               // ablation: low-confidence poses returned unverified
  double units_per_metre = 1.0;  // map units per metre (ScaleDistancesToMapUnits)
  bool quiet = false;
};

void AddLocalizeOptions(CLI::App* app, LocalizeCommandOptions* options);

// Runs the command; progress to stderr, summary to stdout. Throws on bad
// input files (the caller prints the error and exits non-zero).
int RunLocalizeCommand(const LocalizeCommandOptions& options);

}  // namespace ugs
