// ugs-loc: the lean runtime program (docs/cli.md). Without a subcommand it
// localizes a query file: ugs-loc --map MAP --queries Q.json --out R.json;
// `eval` scores results against ground truth, `render` renders a map (the
// same contract and code as ugs-map render), `version` prints the build.
#include <CLI/CLI.hpp>
#include <exception>
#include <iostream>
#include <string>

#include "localize_command.h"
#include "eval_command.h"
#include "ugs/commands/render_command.h"
#include "ugs/version.h"

namespace {

constexpr const char* kVersion = UGS_VERSION_STRING;

std::string OneLine(std::string text) {
  for (char& c : text)
    if (c == '\n' || c == '\r') c = ' ';
  return text;
}

int Fail(const std::string& command, const std::string& reason) {
  std::cerr << "ugs-loc" << (command.empty() ? "" : " " + command) << ": " << OneLine(reason) << "\n";
  return 1;
}

void PrintVersion() {
  std::cout << "ugs-loc " << kVersion << " (C++ " << __cplusplus << ", "
#if defined(__clang__)
            << "clang " << __clang_major__ << "." << __clang_minor__
#elif defined(__GNUC__)
            << "gcc " << __GNUC__ << "." << __GNUC_MINOR__
#else
            << "unknown compiler"
#endif
#ifdef NDEBUG
            << ", optimised"
#else
            << ", debug (assertions on)"
#endif
            << ", CPU renderer)" << std::endl;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"ugs-loc: UGS-Loc runtime (camera relocalization against Gaussian-splat maps; docs/cli.md)"};
  app.require_subcommand(0, 1);
  ugs::LocalizeCommandOptions localize_options;
  ugs::AddLocalizeOptions(&app, &localize_options);

  ugs::RenderCommandOptions render_options;
  CLI::App* render = app.add_subcommand("render", "Render a splat file from a CAMERA.json camera to PNG or EXR");
  ugs::AddRenderCommandOptions(render, &render_options);

  CLI::App* version = app.add_subcommand("version", "Print the version and build");
  ugs::AddEvalSubcommand(app);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == 0) return app.exit(e);
    return Fail(app.get_subcommands().empty() ? "" : app.get_subcommands().front()->get_name(), e.what());
  }

  if (app.get_subcommands().empty()) {
    try {
      return ugs::RunLocalizeCommand(localize_options);
    } catch (const std::exception& e) {
      return Fail("", e.what());
    }
  }
  const std::string command = app.get_subcommands().front()->get_name();
  try {
    if (*version) {
      PrintVersion();
      return 0;
    }
    if (*render) {
      const ugs::RenderCommandReport report = ugs::RunRenderCommand(render_options);
      for (const std::string& note : report.notes) std::cerr << "ugs-loc render: note: " << note << "\n";
      std::cout << ugs::DescribeRenderReport(render_options, report) << std::endl;
      return 0;
    }
  } catch (const std::exception& e) {
    return Fail(command, e.what());
  }
  return Fail(command, "unknown subcommand");
}
