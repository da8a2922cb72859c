// End-to-end tests of the built programs: ugs-map (synth, render, inspect,
// compare) and ugs-loc (render, version). They are found next to this test
// executable's folder (<build>/tests/../mapper/ugs-map); the tests skip when
// the programs have not been built.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "ugs/formats/camera_set.h"
#include "ugs/formats/image.h"
#include "ugs/formats/splat_io.h"

namespace ugs {
namespace {

namespace fs = std::filesystem;

fs::path BuildDir() { return fs::read_symlink("/proc/self/exe").parent_path().parent_path(); }
fs::path UgsMap() { return BuildDir() / "mapper" / "ugs-map"; }
fs::path UgsLoc() { return BuildDir() / "localizer" / "ugs-loc"; }

std::string ReadText(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream out;
  out << in.rdbuf();
  return out.str();
}

struct RunResult {
  int exit_code = -1;
  std::string out, err;
};

// Runs program with args (paths in them must not need quoting beyond '...').
RunResult RunProgram(const fs::path& program, const std::string& args, const fs::path& work) {
  const fs::path out = work / "stdout.txt", err = work / "stderr.txt";
  std::ostringstream command;
  command << "'" << program.string() << "' " << args << " >'" << out.string() << "' 2>'" << err.string() << "'";
  const int status = std::system(command.str().c_str());
  RunResult result;
  result.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  result.out = ReadText(out);
  result.err = ReadText(err);
  return result;
}

int LineCount(const std::string& text) { return int(std::count(text.begin(), text.end(), '\n')); }

// The scene is synthesised once per process, by the first test that needs
// it (ctest runs each test in its own process; the help and bad-input tests
// need none).
class CliTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    work_ = new fs::path(fs::temp_directory_path() / ("ugs_cli_test_" + std::to_string(::getpid())));
    fs::create_directories(*work_);
  }
  static void TearDownTestSuite() {
    fs::remove_all(*work_);
    delete work_;
    delete synth_;
    synth_ = nullptr;
  }
  void SetUp() override {
    // mapper_tests depends on ugs-map and ugs-loc (tests/CMakeLists.txt): a
    // missing program is a broken build, never a skip.
    ASSERT_TRUE(fs::exists(UgsMap())) << UgsMap() << " is not built";
    ASSERT_TRUE(fs::exists(UgsLoc())) << UgsLoc() << " is not built";
  }

  // Runs `ugs-map synth` into Scene() unless done; false if it failed.
  static bool SceneReady() {
    if (!synth_)
      synth_ = new RunResult(RunProgram(
          UgsMap(), "synth --small --width 160 --height 120 --seed 3 --out '" + Scene().string() + "'", Work()));
    return synth_->exit_code == 0;
  }
  static std::string SynthError() { return synth_ ? synth_->err : ""; }

  static fs::path Work() { return *work_; }
  static fs::path Scene() { return *work_ / "scene"; }
  static std::string QueryCamera() { return (Scene() / "query" / "cameras" / "0000.json").string(); }
  static std::string MapArgs(const std::string& map, const std::string& camera, const std::string& out) {
    return "--map '" + map + "' --camera '" + camera + "' --out '" + out + "'";
  }
  RunResult RenderClean(const fs::path& program, const std::string& out) {
    return RunProgram(program, "render " + MapArgs((Scene() / "map.ply").string(), QueryCamera(), out), Work());
  }

  static fs::path* work_;
  static RunResult* synth_;
};
fs::path* CliTest::work_ = nullptr;
RunResult* CliTest::synth_ = nullptr;

TEST_F(CliTest, SynthWritesTheSceneAndSaysWhatItWrote) {
  ASSERT_TRUE(SceneReady()) << SynthError();
  EXPECT_NE(synth_->out.find("Gaussians"), std::string::npos) << synth_->out;
  for (const char* file : {"map.ply", "map_imperfect.ply", "scene.json", "train/transforms.json",
                           "train/images/0000.png", "train/images/0099.png", "query/transforms.json",
                           "query/images/0019.png", "query/cameras/0019.json"})
    EXPECT_TRUE(fs::exists(Scene() / file)) << file;

  const nlohmann::json scene = nlohmann::json::parse(ReadText(Scene() / "scene.json"));
  EXPECT_EQ(scene["seed"], 3);
  EXPECT_EQ(scene["counts"]["training_views"], 100);
  EXPECT_EQ(scene["counts"]["query_views"], 20);
  EXPECT_EQ(scene["counts"]["imperfect_gaussians"].get<int>(),
            scene["counts"]["gaussians"].get<int>() + scene["counts"]["floaters"].get<int>());
  EXPECT_EQ(scene["poorly_seen_region"]["name"], "cabinet_back");
  EXPECT_EQ(scene["files"]["query"]["cameras"].size(), 20u);

  const CameraSet train = ReadTransformsJson((Scene() / "train" / "transforms.json").string());
  ASSERT_EQ(train.images.size(), 100u);
  EXPECT_EQ(train.images[0].camera.width, 160);
  EXPECT_TRUE(fs::exists(train.images[0].image_path)) << train.images[0].image_path;
  const Image photo = ReadImage(train.images[5].image_path);
  EXPECT_EQ(photo.width, 160);
  EXPECT_EQ(photo.height, 120);
}

TEST_F(CliTest, RenderToPngWritesTheSceneAtItsSize) {
  ASSERT_TRUE(SceneReady()) << SynthError();
  const std::string out = (Work() / "clean.png").string();
  const RunResult render = RenderClean(UgsMap(), out);
  ASSERT_EQ(render.exit_code, 0) << render.err;
  EXPECT_NE(render.out.find("rendered 160x120"), std::string::npos) << render.out;
  const Image image = ReadImage(out);
  EXPECT_EQ(image.width, 160);
  EXPECT_EQ(image.channels, 3);
}

void WriteTinyMapAndCamera(const std::string& map_path, const std::string& camera_path);

// The PNG of the one-Gaussian map against its closed form, not against
// another render: the Gaussian sits on the optical axis at z = 2 with
// s = e^-2, so its EWA covariance is (f s / z)^2 + 0.3 times I and each
// channel (SH all zero: colour 0.5) is 0.5 min(0.99, o exp(-r^2 / (2 s2))),
// 0 below the 1/255 skip, on black; 8-bit PNG, so within one level.
TEST_F(CliTest, RenderToPngOfOneGaussianIsItsClosedForm) {
  const std::string map = (Work() / "closed_form.ply").string(), camera = (Work() / "closed_form.json").string();
  WriteTinyMapAndCamera(map, camera);
  const std::string out = (Work() / "closed_form.png").string();
  const RunResult render = RunProgram(UgsMap(), "render " + MapArgs(map, camera, out), Work());
  ASSERT_EQ(render.exit_code, 0) << render.err;
  const Image image = ReadImage(out);
  ASSERT_EQ(image.width, 32);
  ASSERT_EQ(image.height, 24);
  const double opacity = 1.0 / (1.0 + std::exp(-2.0)), s2 = std::pow(30.0 * std::exp(-2.0) / 2.0, 2) + 0.3;
  int lit = 0;
  for (int y = 0; y < image.height; ++y) {
    for (int x = 0; x < image.width; ++x) {
      const double r2 = std::pow(x - 15.5, 2) + std::pow(y - 11.5, 2);
      double alpha = std::min(0.99, opacity * std::exp(-0.5 * r2 / s2));
      if (alpha < 1.0 / 255.0) alpha = 0.0;
      for (int c = 0; c < 3; ++c) ASSERT_NEAR(image.at(x, y, c), 0.5 * alpha, 1.0 / 255.0 + 1e-6) << x << "," << y;
      lit += alpha > 0.1;
    }
  }
  EXPECT_GT(lit, 20);
}

TEST_F(CliTest, ImperfectMapRendersWorseButClose) {
  ASSERT_TRUE(SceneReady()) << SynthError();
  const std::string out = (Work() / "imperfect.png").string();
  const RunResult render =
      RunProgram(UgsMap(), "render " + MapArgs((Scene() / "map_imperfect.ply").string(), QueryCamera(), out), Work());
  ASSERT_EQ(render.exit_code, 0) << render.err;
  const RunResult compare =
      RunProgram(UgsMap(), "compare '" + out + "' '" + (Scene() / "query" / "images" / "0000.png").string() + "'", Work());
  ASSERT_EQ(compare.exit_code, 0) << compare.err;
  const double psnr = std::stod(compare.out.substr(compare.out.find("PSNR ") + 5));
  EXPECT_GT(psnr, 15.0) << compare.out;
  EXPECT_LT(psnr, 60.0) << compare.out;
}

TEST_F(CliTest, RenderToExrHasEveryChannel) {
  ASSERT_TRUE(SceneReady()) << SynthError();
  const std::string out = (Work() / "clean.exr").string();
  const RunResult render = RunProgram(UgsMap(),
                               "render " + MapArgs((Scene() / "map.ply").string(), QueryCamera(), out) +
                                   " --sh-degree 0 --near 0.05 --background 0.2,0.3,0.4 --threads 2",
                               Work());
  ASSERT_EQ(render.exit_code, 0) << render.err;
  int width = 0, height = 0;
  const std::vector<ExrChannel> channels = ReadExr(out, &width, &height);
  EXPECT_EQ(width, 160);
  EXPECT_EQ(height, 120);
  std::vector<std::string> names;
  for (const ExrChannel& c : channels) names.push_back(c.name);
  std::sort(names.begin(), names.end());
  std::vector<std::string> expected = {"A", "B", "G", "R", "depth", "depth_median", "n_contrib"};
  std::sort(expected.begin(), expected.end());
  EXPECT_EQ(names, expected);
  // Inside the closed room every pixel sees a wall 0.3-6 m away.
  for (const ExrChannel& c : channels) {
    if (c.name != "depth_median") continue;
    const auto [lo, hi] = std::minmax_element(c.values.begin(), c.values.end());
    EXPECT_GT(*lo, 0.1f);
    EXPECT_LT(*hi, 6.0f);
  }
}

TEST_F(CliTest, InspectPrintsTheContractJson) {
  ASSERT_TRUE(SceneReady()) << SynthError();
  const RunResult inspect = RunProgram(UgsMap(), "inspect '" + (Scene() / "map.ply").string() + "'", Work());
  ASSERT_EQ(inspect.exit_code, 0) << inspect.err;
  const nlohmann::json summary = nlohmann::json::parse(inspect.out);
  const nlohmann::json scene = nlohmann::json::parse(ReadText(Scene() / "scene.json"));
  EXPECT_EQ(summary["count"], scene["counts"]["gaussians"]);
  EXPECT_EQ(summary["sh_degree"], 1);
  for (const char* key : {"file", "format", "bounds", "opacity", "scale_max", "scale_min", "file_size_bytes",
                          "memory_bytes"})
    EXPECT_TRUE(summary.contains(key)) << key;
  EXPECT_NEAR(summary["bounds"]["max"][2].get<double>(), 3.0, 0.05);
}

TEST_F(CliTest, UgsLocRendersTheSameBytesAndHasAVersion) {
  ASSERT_TRUE(SceneReady()) << SynthError();
  const std::string by_map = (Work() / "by_map.png").string(), by_loc = (Work() / "by_loc.png").string();
  ASSERT_EQ(RenderClean(UgsMap(), by_map).exit_code, 0);
  const RunResult render = RenderClean(UgsLoc(), by_loc);
  ASSERT_EQ(render.exit_code, 0) << render.err;
  EXPECT_EQ(ReadText(by_map), ReadText(by_loc));
  const RunResult version = RunProgram(UgsLoc(), "version", Work());
  EXPECT_EQ(version.exit_code, 0);
  EXPECT_NE(version.out.find("ugs-loc "), std::string::npos) << version.out;
}

// A valid one-Gaussian map and camera, so that each case has one fault.
void WriteTinyMapAndCamera(const std::string& map_path, const std::string& camera_path) {
  GaussianCloud cloud;
  cloud.resize(1);
  cloud.means[2] = 2.f;
  cloud.log_scales = {-2.f, -2.f, -2.f};
  cloud.rotations[0] = 1.f;
  cloud.opacity_logits[0] = 2.f;
  WriteInriaPly(map_path, cloud);
  CameraJson camera;
  camera.camera.width = 32;
  camera.camera.height = 24;
  camera.camera.fx = camera.camera.fy = 30;
  camera.camera.cx = 15.5;
  camera.camera.cy = 11.5;
  WriteCameraJson(camera_path, camera);
}

TEST_F(CliTest, BadInputFailsWithOneLineNamingTheFile) {
  const std::string map = (Work() / "tiny.ply").string();
  const std::string camera = (Work() / "tiny_camera.json").string();
  WriteTinyMapAndCamera(map, camera);
  ASSERT_EQ(RunProgram(UgsMap(), "render " + MapArgs(map, camera, (Work() / "ok.png").string()), Work()).exit_code, 0);
  const std::string missing = (Work() / "no_such_map.ply").string();
  const std::string malformed = (Work() / "malformed_camera.json").string();
  std::ofstream(malformed) << "{\"width\": 160, \"height\": ";
  const std::string jpg = (Work() / "out.jpg").string();

  struct Case {
    fs::path program;
    std::string args, must_name;
  };
  const Case cases[] = {
      {UgsMap(), "render " + MapArgs(missing, camera, (Work() / "x.png").string()), missing},
      {UgsMap(), "render " + MapArgs(map, malformed, (Work() / "x.png").string()), malformed},
      {UgsMap(), "render " + MapArgs(map, camera, jpg), jpg},
      {UgsMap(), "inspect '" + missing + "'", missing},
      {UgsMap(), "compare '" + missing + "' '" + missing + "'", missing},
      {UgsLoc(), "render " + MapArgs(missing, camera, (Work() / "x.png").string()), missing},
      {UgsMap(), "render --map '" + map + "'", "--camera"},
      {UgsMap(), "synth", "--out"},
      {UgsMap(), "", "subcommand"},
  };
  for (const Case& c : cases) {
    if (!fs::exists(c.program)) continue;
    const RunResult result = RunProgram(c.program, c.args, Work());
    EXPECT_EQ(result.exit_code, 1) << c.args;
    EXPECT_EQ(LineCount(result.err), 1) << c.args << "\n" << result.err;
    EXPECT_NE(result.err.find(c.must_name), std::string::npos) << c.args << "\n" << result.err;
  }
}

TEST_F(CliTest, DistortedCameraRendersThePinholeAndSaysSo) {
  ASSERT_TRUE(SceneReady()) << SynthError();
  CameraJson camera = ReadCameraJson(QueryCamera());
  camera.camera.distortion.k1 = 0.05;
  const std::string path = (Work() / "distorted.json").string();
  WriteCameraJson(path, camera);
  const RunResult render =
      RunProgram(UgsMap(), "render " + MapArgs((Scene() / "map.ply").string(), path, (Work() / "d.png").string()), Work());
  ASSERT_EQ(render.exit_code, 0) << render.err;
  EXPECT_NE(render.err.find("distortion"), std::string::npos) << render.err;
  // The same bytes as the camera without its distortion.
  const RunResult pinhole = RunProgram(
      UgsMap(), "render " + MapArgs((Scene() / "map.ply").string(), QueryCamera(), (Work() / "p.png").string()), Work());
  ASSERT_EQ(pinhole.exit_code, 0) << pinhole.err;
  EXPECT_EQ(ReadText(Work() / "d.png"), ReadText(Work() / "p.png"));
}

fs::path ScaffoldFixture(const std::string& name) {
  return fs::path(UGS_SOURCE_DIR) / "tests/fixtures/scaffold_gs" / name;
}

TEST_F(CliTest, ScaffoldFolderThroughEveryCommand) {
  const fs::path folder = ScaffoldFixture("default");
  const std::string camera = (folder / "expected" / "view_1.camera.json").string();
  const std::string map = (Work() / "scaffold.vdb").string();
  const RunResult import = RunProgram(UgsMap(), "import '" + folder.string() + "' --out '" + map + "'", Work());
  ASSERT_EQ(import.exit_code, 0) << import.err;
  EXPECT_NE(import.out.find("Scaffold-GS anchors"), std::string::npos) << import.out;
  EXPECT_NE(import.out.find("iteration 30000"), std::string::npos) << import.out;

  const RunResult older =
      RunProgram(UgsMap(), "inspect '" + folder.string() + "' --iteration 7000", Work());
  ASSERT_EQ(older.exit_code, 0) << older.err;
  EXPECT_EQ(nlohmann::json::parse(older.out)["iteration"], 7000);
  const RunResult inspect = RunProgram(UgsMap(), "inspect '" + map + "'", Work());
  ASSERT_EQ(inspect.exit_code, 0) << inspect.err;
  const nlohmann::json summary = nlohmann::json::parse(inspect.out);
  EXPECT_EQ(summary["model"], "scaffold-gs");
  EXPECT_EQ(summary["offsets_per_anchor"], 10);

  // Both programs render the folder and the map file to the same bytes.
  const std::string a = (Work() / "scaffold_folder.png").string(), b = (Work() / "scaffold_map.png").string();
  const std::string c = (Work() / "scaffold_loc.png").string();
  const RunResult render = RunProgram(UgsMap(), "render " + MapArgs(folder.string(), camera, a) + " --near 0.2", Work());
  ASSERT_EQ(render.exit_code, 0) << render.err;
  EXPECT_NE(render.out.find("neural Gaussians decoded from"), std::string::npos) << render.out;
  ASSERT_EQ(RunProgram(UgsMap(), "render " + MapArgs(map, camera, b) + " --near 0.2", Work()).exit_code, 0);
  ASSERT_EQ(RunProgram(UgsLoc(), "render " + MapArgs(map, camera, c) + " --near 0.2", Work()).exit_code, 0);
  EXPECT_EQ(ReadText(a), ReadText(b));
  EXPECT_EQ(ReadText(a), ReadText(c));

  const std::string ply = (Work() / "scaffold_export.ply").string();
  const RunResult exported =
      RunProgram(UgsMap(), "export --map '" + map + "' --camera '" + camera + "' --near 0.2 --out '" + ply + "'", Work());
  ASSERT_EQ(exported.exit_code, 0) << exported.err;
  // The export renders as the map does from that view.
  const std::string d = (Work() / "scaffold_export.png").string();
  ASSERT_EQ(RunProgram(UgsMap(), "render " + MapArgs(ply, camera, d) + " --near 0.2", Work()).exit_code, 0);
  EXPECT_EQ(ReadText(a), ReadText(d));
}

TEST_F(CliTest, BrokenScaffoldFoldersFailWithOneLineNamingTheFile) {
  const fs::path broken = Work() / "broken_scaffold";
  fs::remove_all(broken);
  fs::copy(ScaffoldFixture("default"), broken, fs::copy_options::recursive);
  const fs::path iteration = broken / "point_cloud" / "iteration_30000";
  const std::string mlp = (iteration / "cov_mlp.pt").string();
  const std::string bytes = ReadText(mlp);
  std::ofstream(mlp, std::ios::binary) << bytes.substr(0, bytes.size() / 2);
  const std::string camera = (ScaffoldFixture("default") / "expected" / "view_0.camera.json").string();
  const std::string out = (Work() / "x.png").string();
  struct Case {
    fs::path program;
    std::string args, must_name;
  };
  const Case cases[] = {
      {UgsMap(), "import '" + broken.string() + "' --out '" + (Work() / "b.vdb").string() + "'", "cov_mlp.pt"},
      {UgsMap(), "render " + MapArgs(broken.string(), camera, out), "cov_mlp.pt"},
      {UgsLoc(), "render " + MapArgs(broken.string(), camera, out), "cov_mlp.pt"},
      {UgsMap(), "inspect '" + broken.string() + "' --iteration 123", "123"},
      {UgsMap(), "inspect '" + Work().string() + "'", "not a Scaffold-GS output folder"},
      {UgsMap(), "export --map '" + ScaffoldFixture("default").string() + "' --out '" + (Work() / "e.ply").string() + "'",
       "--camera"},
      {UgsMap(), "export --map '" + ScaffoldFixture("default").string() + "' --color-by heat --out '" +
                     (Work() / "e.ply").string() + "'",
       "heat"},
  };
  for (const Case& c : cases) {
    const RunResult result = RunProgram(c.program, c.args, Work());
    EXPECT_EQ(result.exit_code, 1) << c.args;
    EXPECT_EQ(LineCount(result.err), 1) << c.args << "\n" << result.err;
    EXPECT_NE(result.err.find(c.must_name), std::string::npos) << c.args << "\n" << result.err;
  }
}

TEST_F(CliTest, HelpEverywhere) {
  for (const char* args : {"--help", "synth --help", "render --help", "inspect --help", "compare --help",
                           "import --help", "export --help", "bake --help"}) {
    const RunResult help = RunProgram(UgsMap(), args, Work());
    EXPECT_EQ(help.exit_code, 0) << args;
    EXPECT_NE(help.out.find("Usage"), std::string::npos) << args;
  }
  for (const char* args : {"--help", "render --help", "version --help"}) {
    const RunResult help = RunProgram(UgsLoc(), args, Work());
    EXPECT_EQ(help.exit_code, 0) << args;
    EXPECT_NE(help.out.find("Usage"), std::string::npos) << args;
  }
}

}  // namespace
}  // namespace ugs
