// ugs-map: the offline program (built-in scene, import, rendering,
// inspection, export, comparison, Fisher baking). main only parses and
// prints: each subcommand's work is a library function (docs/cli.md).
#include <CLI/CLI.hpp>
#include <cstdint>
#include <exception>
#include <iostream>
#include <string>
#include <unistd.h>
#include <cstdio>

#include "ugs/mapper/bake.h"
#include "ugs/mapper/export.h"
#include "ugs/mapper/image_compare.h"
#include "ugs/mapper/import.h"
#include "ugs/mapper/inspect.h"
#include "ugs/mapper/scaffold_distill.h"
#include "ugs/training/train_command.h"
#include "ugs/mapper/synth_scene.h"
#include "ugs/commands/render_command.h"
#include "ugs/version.h"

namespace {

// Every failure is one line on stderr: scripts show it as is.
std::string OneLine(std::string text) {
  for (char& c : text)
    if (c == '\n' || c == '\r') c = ' ';
  return text;
}

int Fail(const std::string& command, const std::string& reason) {
  std::cerr << "ugs-map" << (command.empty() ? "" : " " + command) << ": " << OneLine(reason) << "\n";
  return 1;
}

struct SynthArguments {
  std::string out;
  std::uint64_t seed = 1;
  int width = 0, height = 0;  // 0: the scene's default
  bool small = false;
  int threads = 0;
};

int RunSynth(const SynthArguments& args) {
  ugs::SynthSceneOptions options = args.small ? ugs::SynthSceneOptions::Small() : ugs::SynthSceneOptions();
  options.seed = args.seed;
  // One of the two alone keeps the 4:3 aspect of the scene's camera.
  if (args.width > 0) options.width = args.width;
  if (args.height > 0) options.height = args.height;
  if (args.width > 0 && args.height <= 0) options.height = (args.width * 3 + 2) / 4;
  if (args.height > 0 && args.width <= 0) options.width = (args.height * 4 + 1) / 3;
  options.num_threads = args.threads;
  std::cout << ugs::DescribeSynthSceneReport(ugs::WriteSynthScene(args.out, options)) << std::endl;
  return 0;
}

int RunRender(const ugs::RenderCommandOptions& options) {
  const ugs::RenderCommandReport report = ugs::RunRenderCommand(options);
  for (const std::string& note : report.notes) std::cerr << "ugs-map render: note: " << note << "\n";
  std::cout << ugs::DescribeRenderReport(options, report) << std::endl;
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"ugs-map: offline tools for UGS-Loc Gaussian-splat maps (docs/cli.md)"};
  app.require_subcommand(1);

  SynthArguments synth_args;
  CLI::App* synth = app.add_subcommand("synth", "Write the built-in procedural room scene (docs/synth-scene.md)");
  synth->add_option("--out", synth_args.out, "Output folder (created if needed)")->required();
  synth->add_option("--seed", synth_args.seed, "Random seed; the same seed writes the same bytes");
  synth->add_option("--width", synth_args.width, "Image width in pixels (default 640; --small: 320); alone, the height follows at 4:3")
      ->check(CLI::Range(16, 8192));
  synth->add_option("--height", synth_args.height, "Image height in pixels (default 480; --small: 240); alone, the width follows at 4:3")
      ->check(CLI::Range(16, 8192));
  synth->add_flag("--small", synth_args.small, "Small scene (6 cm spacing, ~24k Gaussians) for tests and demos");
  synth->add_option("--threads", synth_args.threads, "Renderer threads (0: all cores)");

  ugs::RenderCommandOptions render_options;
  CLI::App* render = app.add_subcommand("render", "Render a splat file from a CAMERA.json camera to PNG or EXR");
  ugs::AddRenderCommandOptions(render, &render_options);

  const std::string any_map = "Map: map file (.vdb), splat file (INRIA PLY, compressed PLY, .spz) or Scaffold-GS folder";
  const std::string iteration_help = "Scaffold-GS folders: read point_cloud/iteration_N (default: the highest)";

  ugs::ImportOptions import_options;
  CLI::App* import = app.add_subcommand("import", "Write any map source as a map file (.vdb) for ugs-loc");
  import->add_option("source", import_options.source_path, any_map)->required();
  import->add_option("--out", import_options.output_path, "Map file to write (.vdb)")->required();
  import->add_option("--iteration", import_options.scaffold_iteration, iteration_help);

  std::string inspect_path;
  ugs::InspectOptions inspect_options;
  CLI::App* inspect = app.add_subcommand("inspect", "Print a JSON summary of a map");
  inspect->add_option("file", inspect_path, any_map)->required();
  inspect->add_option("--iteration", inspect_options.scaffold_iteration, iteration_help);
  inspect->add_option("--cameras", inspect_options.cameras_path,
                      "Scaffold-GS maps: also measure the kept fraction at these views (transforms.json or COLMAP)");

  ugs::ExportOptions export_options;
  CLI::App* export_command =
      app.add_subcommand("export", "Write a map as an INRIA 3DGS PLY (Scaffold-GS: decoded at one view or merged)");
  export_command->add_option("--map", export_options.map_path, any_map)->required();
  export_command->add_option("--iteration", export_options.scaffold_iteration, iteration_help);
  export_command->add_option("--out", export_options.output_path, "PLY to write")->required();
  export_command->add_option("--camera", export_options.camera_path,
                             "Scaffold-GS: the neural Gaussians decoded at this view (CAMERA.json)");
  export_command->add_option("--cameras", export_options.cameras_path,
                             "Scaffold-GS: merged over these views (transforms.json or COLMAP), SH fitted");
  export_command->add_option("--sh-degree", export_options.sh_degree, "Merged exports: SH degree fitted (0..3)");
  export_command->add_option("--near", export_options.near_plane, "Decoder prefilter near plane");
  export_command->add_option("--threads", export_options.num_threads, "Threads (0: all cores)");
  export_command->add_option("--color-by", export_options.color_by,
                             "map (its own colours) or uncertainty (the baked uncertainty on viridis, unconstrained "
                             "Gaussians red; the scale beside the PLY as .scale.json and .scale.png)")
      ->capture_default_str();
  export_command->add_option("--color-percentile-low", export_options.colours.low_percentile,
                             "--color-by uncertainty: the colour map's low end, a percentile of the constrained "
                             "Gaussians' log uncertainty")
      ->capture_default_str();
  export_command->add_option("--color-percentile-high", export_options.colours.high_percentile,
                             "--color-by uncertainty: the colour map's high end, a percentile")
      ->capture_default_str();

  ugs::BakeOptions bake_options;
  CLI::App* bake =
      app.add_subcommand("bake", "Bake per-Gaussian Fisher uncertainty into a map file (docs/uncertainty.md)");
  bake->add_option("--map", bake_options.map_path, any_map)->required();
  bake->add_option("--iteration", bake_options.scaffold_iteration, iteration_help);
  bake->add_option("--cameras", bake_options.cameras_path, "Training views: transforms.json or COLMAP model")
      ->required();
  bake->add_option("--split", bake_options.split_path,
                   "split.json: bake over its \"train\" list of --cameras only (the training views)");
  bake->add_option("--out", bake_options.output_path, "Baked map file (.vdb)")->required();
  bake->add_option("--params", bake_options.parameter_groups,
                   "Parameter groups of the uncertainty: mean, log_scale, rotation, opacity, colour (default mean); "
                   "Scaffold-GS: offset, feature (default both)")
      ->delimiter(',');
  bake->add_option("--lambda", bake_options.lambda, "Damping: variance = 1 / (information + lambda)");
  bake->add_option("--output", bake_options.output, "Likelihood on: rgb, depth or rgb+depth");
  bake->add_option("--width", bake_options.width, "Fisher render width (cameras scaled; 0: their own)");
  bake->add_option("--voxel-size", bake_options.voxel_size, "Uncertainty field voxel size (0: automatic)");
  bake->add_option("--threads", bake_options.num_threads, "Threads (0: all cores)");
  bake->add_option("--retrieval", bake_options.retrieval.source,
                   "Retrieval index of the views: auto (photos when on disk, else renders), photos, renders, none");
  bake->add_option("--retrieval-words", bake_options.retrieval.vlad.num_words, "Retrieval vocabulary size (VLAD words)");
  bake->add_option("--retrieval-width", bake_options.retrieval.vlad.working_width,
                   "Width images are resized to for the retrieval features");
  bake->add_option("--export-fisher", bake_options.fisher_csv_path,
                   "Also write the Fisher diagonal as CSV (one row per Gaussian; Scaffold-GS: F_offsets.csv and "
                   "F_features.csv)");

  ugs::DistillCommandOptions distill_options;
  CLI::App* distill = app.add_subcommand(
      "distill", "Fit a Scaffold-GS model to an explicit map at the cameras' views and write it as a map file (.vdb)");
  distill->add_option("--map", distill_options.map_path, "Explicit map: splat file or map file holding Gaussians")
      ->required();
  distill->add_option("--cameras", distill_options.cameras_path, "Views to fit at: transforms.json or COLMAP model")
      ->required();
  distill->add_option("--out", distill_options.output_path, "Map file to write (.vdb)")->required();
  distill->add_option("--iterations", distill_options.distill.iterations, "Adam steps, one view each")
      ->check(CLI::NonNegativeNumber);
  distill->add_option("--seed", distill_options.distill.seed, "Random seed; the same seed writes the same model");
  distill->add_option("--threads", distill_options.distill.num_threads, "Threads (0: all cores)");
  distill->add_option("--voxel-size", distill_options.distill.voxel_size,
                      "Anchor voxel edge (0: automatic, about n_offsets Gaussians per voxel)");

  ugs::TrainCommandOptions train_options;
  CLI::App* train = app.add_subcommand(
      "train", "Train a Scaffold-GS map from posed photos and write it as a map file (.vdb) (docs/training.md)");
  train->add_option("--images", train_options.images_dir, "Folder the camera file's image paths resolve against")
      ->required();
  train->add_option("--cameras", train_options.cameras_path, "Poses and intrinsics: transforms.json or COLMAP model")
      ->required();
  train->add_option("--out", train_options.output_path, "Map file to write (.vdb)")->required();
  train->add_option("--model", train_options.model, "scaffold (default) or 3dgs (the INRIA recipe)");
  train->add_option("--retrieval", train_options.retrieval.source,
                    "Retrieval index: auto or photos (the training photos), renders (of the trained map), none");
  train->add_option("--retrieval-words", train_options.retrieval.vlad.num_words, "Retrieval vocabulary size");
  train->add_option("--iterations", train_options.train.iterations,
                    "Iterations (one photo each); the schedule is the reference's, scaled to this length");
  train->add_option("--time-budget", train_options.train.time_budget_seconds,
                    "Seconds for the whole command: the schedule is compressed to fit (0: off)");
  train->add_option("--downscale", train_options.downscale, "Divide the photos' width and height by this");
  train->add_option("--split", train_options.split_path, "JSON with \"train\" and \"test\" lists of image paths");
  train->add_option("--test-every", train_options.test_every, "Hold out every K-th image by name order");
  train->add_option("--init", train_options.init, "Initial points: auto, points3d, triangulate or random");
  train->add_option("--masks", train_options.masks_dir, "Folder of masks (black = ignore), <image path>.png");
  train->add_option("--appearance-dim", train_options.scaffold_init.config.appearance_dim,
                    "Per-photo appearance embedding width (0: none, as the reference scripts)");
  train->add_option("--voxel-size", train_options.scaffold_init.config.voxel_size,
                    "Anchor voxel edge in world units (0: from the points' spacing)");
  train->add_option("--random-points", train_options.random_points, "Points drawn for --init random");
  train->add_option("--init-downscale", train_options.init_downscale,
                    "Downscale of the photos the triangulation sees (0: --downscale)");
  train->add_option("--coarse-until", train_options.train.coarse_until,
                    "Train on half-size photos until this fraction of the run (CPU speed-up; 0: off)");
  train->add_option("--seed", train_options.seed, "Random seed; the same seed and thread count write the same map");
  train->add_option("--threads", train_options.threads, "Threads (0: all cores)");
  train->add_option("--densify-until", train_options.gaussians.densify_until,
                    "3dgs: densify until this reference iteration of 30000 (0: never; default 15000)");
  train->add_option("--checkpoint-every", train_options.checkpoint_every,
                    "Every N iterations write <out>.ckpt.vdb and <out>.ckpt.state (0: never)");
  train->add_option("--resume", train_options.resume_path, "Continue the run of this .ckpt.state file");
  train->add_option("--report", train_options.report_path, "Write the report (per-view PSNR/SSIM, times) as JSON");
  bool no_progress_bar = false;
  train->add_flag("--no-progress-bar", no_progress_bar, "Plain progress lines even on a terminal");

  std::string compare_a, compare_b;
  CLI::App* compare = app.add_subcommand("compare", "Print the PSNR between two images of the same size");
  compare->add_option("a", compare_a, "First image (PNG/JPEG)")->required();
  compare->add_option("b", compare_b, "Second image (PNG/JPEG)")->required();

  CLI::App* version = app.add_subcommand("version", "Print the version");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // --help and friends exit 0 with their text; real errors get one line.
    if (e.get_exit_code() == 0) return app.exit(e);
    return Fail(app.get_subcommands().empty() ? "" : app.get_subcommands().front()->get_name(), e.what());
  }

  const std::string command = app.get_subcommands().front()->get_name();
  try {
    if (*version) {
      std::cout << "ugs-map " << UGS_VERSION_STRING << std::endl;
      return 0;
    }
    if (*synth) return RunSynth(synth_args);
    if (*render) return RunRender(render_options);
    if (*bake) {
      const ugs::BakeReport report = ugs::Bake(bake_options, [](int done, int total) {
        if (done == total || done % 10 == 0) std::cerr << "\rugs-map bake: view " << done << "/" << total << std::flush;
      });
      std::cerr << "\n";
      std::cout << ugs::DescribeBakeReport(bake_options, report) << std::endl;
      return 0;
    }
    if (*inspect) {
      std::cout << ugs::InspectMap(inspect_path, inspect_options) << std::endl;
      return 0;
    }
    if (*import) {
      std::cout << ugs::DescribeImportReport(import_options, ugs::Import(import_options)) << std::endl;
      return 0;
    }
    if (*export_command) {
      const ugs::ExportReport report = ugs::Export(export_options, [](int done, int total) {
        if (done == total || done % 10 == 0) std::cerr << "\rugs-map export: view " << done << "/" << total << std::flush;
      });
      if (report.num_views > 1) std::cerr << "\n";
      for (const std::string& note : report.notes) std::cerr << "ugs-map export: note: " << note << "\n";
      std::cout << ugs::DescribeExportReport(export_options, report) << std::endl;
      return 0;
    }
    if (*distill) {
      std::cout << ugs::DescribeDistillCommandReport(distill_options, ugs::RunDistillCommand(distill_options))
                << std::endl;
      return 0;
    }
    if (*train) {
      train_options.progress_bar = !no_progress_bar && isatty(fileno(stderr));
      const ugs::TrainCommandReport report = ugs::RunTrainCommand(train_options, std::cerr);
      std::cout << ugs::DescribeTrainReport(report) << std::flush;
      return 0;
    }
    if (*compare) {
      std::cout << ugs::DescribeImageComparison(ugs::CompareImageFiles(compare_a, compare_b)) << std::endl;
      return 0;
    }
  } catch (const std::exception& e) {
    return Fail(command, e.what());
  }
  return Fail(command, "unknown subcommand");
}
