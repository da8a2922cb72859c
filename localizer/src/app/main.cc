// ugs-loc: the lean runtime program. For now `render` (the same contract and
// code as ugs-map render: ugs/render/render_output.h) and `version`; the
// localization commands come later (docs/cli.md).
#include <CLI/CLI.hpp>
#include <exception>
#include <iostream>
#include <string>

#include "ugs/render/render_output.h"

namespace {

// Keep in step with project(... VERSION) in the top CMakeLists.txt.
constexpr const char* kVersion = UGS_VERSION;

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
  app.require_subcommand(1);

  ugs::RenderCommandOptions render_options;
  CLI::App* render = app.add_subcommand("render", "Render a splat file from a CAMERA.json camera to PNG or EXR");
  ugs::AddRenderCommandOptions(render, &render_options);

  CLI::App* version = app.add_subcommand("version", "Print the version and build");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == 0) return app.exit(e);
    return Fail(app.get_subcommands().empty() ? "" : app.get_subcommands().front()->get_name(), e.what());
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
