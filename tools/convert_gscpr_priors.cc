// ugs-convert-gscpr-priors: a GS-CPR coarse pose file -> Q.json for its own
// dataset (7-Scenes, 12-Scenes, Cambridge), with the dataset's intrinsics and,
// given a ground-truth file, the ground truth (docs/queries.md).
#include <CLI/CLI.hpp>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <iostream>
#include <string>

#include "ugs/query_sets/gscpr_convert.h"
#include "ugs/formats/queries.h"

namespace {

namespace fs = std::filesystem;

// "poses_pgt_7scenes_chess_.txt" -> "chess"; "" when the name has another form.
std::string SceneFromFileName(const std::string& path) {
  std::string name = fs::path(path).filename().string();
  for (const char* prefix : {"poses_pgt_7scenes_", "poses_pgt_12scenes_", "poses_Cambridge_"}) {
    const std::string p = prefix;
    if (name.rfind(p, 0) == 0 && name.size() > p.size() + 5 && name.compare(name.size() - 5, 5, "_.txt") == 0) {
      return name.substr(p.size(), name.size() - p.size() - 5);
    }
  }
  return "";
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"ugs-convert-gscpr-priors: GS-CPR coarse poses -> Q.json (docs/queries.md)"};
  ugs::GscprConvertOptions options;
  std::string dataset = "7scenes", out_path;
  app.add_option("--coarse", options.coarse_path, "GS-CPR coarse pose file (name qw qx qy qz tx ty tz ...)")
      ->required();
  app.add_option("--dataset", dataset, "7scenes, 12scenes or cambridge")->required();
  app.add_option("--scene", options.scene, "scene name (default: from the file name); 7-Scenes picks its focal by it");
  app.add_option("--images-root", options.images_root, "folder the image paths are written under (need not exist)")
      ->required();
  app.add_flag("--flat-names", options.flat_names,
                 "write ACE-style flat image names (seq-03-frame-000000.color.png) instead of the dataset layout");
  app.add_option("--ground-truth", options.ground_truth_path, "ground truth: visloc pgt *_test.txt or the same layout");
  app.add_option("--calibration", options.calibration_dir, "Cambridge: ACE's per-image calibration folder");
  app.add_option("--focal", options.focal, "one focal (px, at the dataset's resolution) for every image");
  app.add_option("--source", options.source, "prior source label (default: the estimator folder, e.g. dfnet)");
  app.add_option("--out", out_path, "the Q.json to write")->required();
  CLI11_PARSE(app, argc, argv);

  try {
    options.dataset = ugs::ParseBenchmarkDataset(dataset);
    if (options.scene.empty()) options.scene = SceneFromFileName(options.coarse_path);
    if (options.source.empty()) {
      // gscpr_coarse_poses/<estimator>/<dataset>/<file>
      options.source = fs::absolute(options.coarse_path).parent_path().parent_path().filename().string();
      if (options.source.empty()) options.source = "gscpr";
    }
    ugs::GscprConvertSummary summary;
    const ugs::QuerySet set = ugs::ConvertGscprPriors(options, &summary);
    ugs::WriteQueries(out_path, set);
    std::printf("%s %s: %zu priors (source \"%s\"), %zu with ground truth (of %zu ground-truth lines)\n",
                ugs::BenchmarkDatasetName(options.dataset), options.scene.c_str(), summary.priors,
                options.source.c_str(), summary.with_ground_truth, summary.ground_truth_lines);
    if (!set.queries.empty()) {
      const ugs::PinholeCamera& camera = set.queries.front().camera;
      std::printf("camera %dx%d, principal point (%.1f, %.1f), focal %.3f..%.3f px from %s\n", camera.width,
                  camera.height, camera.cx, camera.cy, summary.focal_min, summary.focal_max,
                  summary.focal_rule.c_str());
      std::printf("images under %s, e.g. %s\n", options.images_root.c_str(), set.queries.front().image_path.c_str());
    }
    std::printf("wrote %s\n", out_path.c_str());
    return 0;
  } catch (const std::exception& e) {
    std::string message = e.what();
    for (char& c : message)
      if (c == '\n') c = ' ';
    std::cerr << "ugs-convert-gscpr-priors: " << message << "\n";
    return 1;
  }
}
