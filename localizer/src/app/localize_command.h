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
  double units_per_metre = 1.0;  // map units per metre (ScaleDistancesToMapUnits)
  bool quiet = false;
};

void AddLocalizeOptions(CLI::App* app, LocalizeCommandOptions* options);

// Runs the command; progress to stderr, summary to stdout. Throws on bad
// input files (the caller prints the error and exits non-zero).
int RunLocalizeCommand(const LocalizeCommandOptions& options);

}  // namespace ugs
