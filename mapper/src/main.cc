// ugs-map: the offline program (built-in scene, rendering, inspection,
// comparison; later Fisher baking and training). main only parses and prints:
// each subcommand's work is a library function (docs/cli.md).
#include <CLI/CLI.hpp>
#include <cstdint>
#include <exception>
#include <iostream>
#include <string>

#include "ugs/mapper/bake.h"
#include "ugs/mapper/image_compare.h"
#include "ugs/mapper/inspect.h"
#include "ugs/mapper/synth_scene.h"
#include "ugs/commands/render_command.h"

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

  std::string inspect_path;
  CLI::App* inspect = app.add_subcommand("inspect", "Print a JSON summary of a splat file or baked map");
  inspect->add_option("file", inspect_path, "Splat file (INRIA PLY, compressed PLY, .spz) or baked map (.vdb)")
      ->required();

  ugs::BakeOptions bake_options;
  CLI::App* bake =
      app.add_subcommand("bake", "Bake per-Gaussian Fisher uncertainty into a map file (docs/uncertainty.md)");
  bake->add_option("--map", bake_options.map_path, "Splat file: INRIA PLY, compressed PLY or .spz")->required();
  bake->add_option("--cameras", bake_options.cameras_path, "Training views: transforms.json or COLMAP model")
      ->required();
  bake->add_option("--out", bake_options.output_path, "Baked map file (.vdb)")->required();
  bake->add_option("--params", bake_options.parameter_groups,
                   "Parameter groups of the uncertainty: mean, log_scale, rotation, opacity, colour")
      ->delimiter(',');
  bake->add_option("--lambda", bake_options.lambda, "Damping: variance = 1 / (information + lambda)");
  bake->add_option("--output", bake_options.output, "Likelihood on: rgb, depth or rgb+depth");
  bake->add_option("--width", bake_options.width, "Fisher render width (cameras scaled; 0: their own)");
  bake->add_option("--voxel-size", bake_options.voxel_size, "Uncertainty field voxel size (0: automatic)");
  bake->add_option("--threads", bake_options.num_threads, "Threads (0: all cores)");
  bake->add_option("--export-fisher", bake_options.fisher_csv_path,
                   "Also write the Fisher diagonal as CSV (one row per Gaussian)");

  std::string compare_a, compare_b;
  CLI::App* compare = app.add_subcommand("compare", "Print the PSNR between two images of the same size");
  compare->add_option("a", compare_a, "First image (PNG/JPEG)")->required();
  compare->add_option("b", compare_b, "Second image (PNG/JPEG)")->required();

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // --help and friends exit 0 with their text; real errors get one line.
    if (e.get_exit_code() == 0) return app.exit(e);
    return Fail(app.get_subcommands().empty() ? "" : app.get_subcommands().front()->get_name(), e.what());
  }

  const std::string command = app.get_subcommands().front()->get_name();
  try {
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
      std::cout << ugs::InspectSplatFile(inspect_path) << std::endl;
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
