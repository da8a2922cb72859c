// `ugs-map train` end to end, as a user runs it: a folder of posed photos
// (renders of the small built-in scene, written as PNGs with a
// transforms.json) in, a map file and a report out; bad input exits 1 with a
// message naming the option or file.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <variant>

#include "ugs/formats/camera_set.h"
#include "ugs/formats/image.h"
#include "ugs/formats/map_file.h"
#include "ugs/mapper/synth_scene.h"
#include "ugs/render/rasterizer.h"

namespace ugs {
namespace {
namespace fs = std::filesystem;

fs::path UgsMap() { return fs::read_symlink("/proc/self/exe").parent_path().parent_path() / "mapper" / "ugs-map"; }

struct CommandRun {
  int exit_code = -1;
  std::string out, err;
};

std::string ReadText(const fs::path& path) {
  std::ifstream in(path);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

class TrainCommandTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new fs::path(fs::temp_directory_path() / ("ugs_train_cli_" + std::to_string(::getpid())));
    fs::create_directories(*dir_ / "photos" / "images");
    SynthSceneOptions options = SynthSceneOptions::Small();
    options.width = 160;
    options.height = 120;
    options.num_training_views = 20;
    options.num_query_views = 2;
    const SynthScene scene = MakeSynthScene(options);
    CameraSet set = scene.training_views;
    Renderer renderer;
    RenderResult result;
    for (std::size_t v = 0; v < set.images.size(); ++v) {
      PosedImage& image = set.images[v];
      image.name = "images/" + std::to_string(1000 + v) + ".png";
      renderer.Render(scene.clean, image.camera, image.cam_from_world, SynthRenderOptions(options), {}, &result);
      Image photo(image.camera.width, image.camera.height, 3);
      photo.data = result.rgb;
      WritePng((*dir_ / "photos" / image.name).string(), photo);
    }
    WriteTransformsJson((*dir_ / "photos" / "transforms.json").string(), set);
  }
  static void TearDownTestSuite() {
    fs::remove_all(*dir_);
    delete dir_;
  }
  void SetUp() override { ASSERT_TRUE(fs::exists(UgsMap())) << UgsMap() << " is not built"; }

  static CommandRun Train(const std::string& args) {
    const fs::path out = *dir_ / "stdout.txt", err = *dir_ / "stderr.txt";
    const std::string command = "'" + UgsMap().string() + "' train --images '" + (*dir_ / "photos").string() +
                                "' --cameras '" + (*dir_ / "photos" / "transforms.json").string() + "' " + args +
                                " >'" + out.string() + "' 2>'" + err.string() + "'";
    const int status = std::system(command.c_str());
    return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, ReadText(out), ReadText(err)};
  }
  static std::string Path(const std::string& name) { return (*dir_ / name).string(); }

  static fs::path* dir_;
};
fs::path* TrainCommandTest::dir_ = nullptr;

TEST_F(TrainCommandTest, TrainsWritesTheMapAndTheReport) {
  const CommandRun run = Train("--test-every 5 --iterations 150 --out '" + Path("map.vdb") + "' --report '" +
                        Path("report.json") + "' --threads 2");
  ASSERT_EQ(run.exit_code, 0) << run.err;
  EXPECT_NE(run.out.find("held-out views (4)"), std::string::npos) << run.out;
  EXPECT_NE(run.err.find("initial points (triangulate)"), std::string::npos) << run.err;
  const UncertaintyMap map = ReadMapFile(Path("map.vdb"));
  ASSERT_TRUE(std::holds_alternative<ScaffoldGsModel>(map.model));
  EXPECT_EQ(map.provenance.num_views, 16);
  // The retrieval index of the 16 training photos, as the trainer loaded them.
  ASSERT_EQ(map.retrieval.views.size(), 16u);
  EXPECT_EQ(map.retrieval.source, "photos");
  EXPECT_EQ(map.retrieval.views[0].camera.width, 160);
  EXPECT_NE(run.out.find("retrieval index: 16 views (photos)"), std::string::npos) << run.out;
  const nlohmann::json report = nlohmann::json::parse(ReadText(Path("report.json")));
  EXPECT_EQ(report["retrieval"]["source"], "photos");
  EXPECT_EQ(report["num_train"], 16);
  EXPECT_EQ(report["num_test"], 4);
  EXPECT_EQ(report["training"]["iterations"], 150);
  EXPECT_EQ(report["test_views"]["views"].size(), 4u);
  EXPECT_GT(report["test_views"]["mean_psnr"].get<double>(), 12.0);
  EXPECT_GT(report["init"]["points"].get<int>(), 200);
  EXPECT_LT(report["training"]["last_loss"].get<double>(), report["training"]["first_loss"].get<double>());
  for (const char* phase : {"load", "init", "train", "evaluate", "write", "total"})
    EXPECT_TRUE(report["seconds"].contains(phase)) << phase;
}

TEST_F(TrainCommandTest, TrainsA3dgsMap) {
  const CommandRun run = Train("--model 3dgs --test-every 5 --iterations 120 --out '" + Path("gs.vdb") + "' --report '" +
                               Path("gs.json") + "'");
  ASSERT_EQ(run.exit_code, 0) << run.err;
  const UncertaintyMap map = ReadMapFile(Path("gs.vdb"));
  ASSERT_TRUE(std::holds_alternative<GaussianCloud>(map.model));
  EXPECT_EQ(std::get<GaussianCloud>(map.model).sh_degree, 3);
  const nlohmann::json report = nlohmann::json::parse(ReadText(Path("gs.json")));
  EXPECT_EQ(report["model"], "3dgs");
  EXPECT_LT(report["training"]["last_loss"].get<double>(), report["training"]["first_loss"].get<double>());
  EXPECT_NE(run.out.find("Gaussians"), std::string::npos) << run.out;

  // --retrieval none writes a map without an index.
  ASSERT_EQ(Train("--model 3dgs --iterations 20 --retrieval none --out '" + Path("bare.vdb") + "'").exit_code, 0);
  EXPECT_TRUE(ReadMapFile(Path("bare.vdb")).retrieval.empty());
}

TEST_F(TrainCommandTest, SameSeedWritesTheSameModel) {
  ASSERT_EQ(Train("--init random --random-points 3000 --iterations 40 --seed 5 --out '" + Path("a.vdb") + "'")
                .exit_code, 0);
  ASSERT_EQ(Train("--init random --random-points 3000 --iterations 40 --seed 5 --out '" + Path("b.vdb") + "'")
                .exit_code, 0);
  const ScaffoldGsModel a = std::get<ScaffoldGsModel>(ReadMapFile(Path("a.vdb")).model);
  const ScaffoldGsModel b = std::get<ScaffoldGsModel>(ReadMapFile(Path("b.vdb")).model);
  EXPECT_EQ(a.features, b.features);
  EXPECT_EQ(a.offsets, b.offsets);
  EXPECT_EQ(a.color_mlp, b.color_mlp);
}

TEST_F(TrainCommandTest, CheckpointsAndResumes) {
  const std::string common = "--init random --random-points 2000 --iterations 60 --seed 2 ";
  ASSERT_EQ(Train(common + "--out '" + Path("full.vdb") + "'").exit_code, 0);
  const CommandRun first = Train(common + "--checkpoint-every 25 --out '" + Path("part.vdb") + "'");
  ASSERT_EQ(first.exit_code, 0) << first.err;
  ASSERT_TRUE(fs::exists(Path("part.vdb.ckpt.state")));
  ASSERT_TRUE(fs::exists(Path("part.vdb.ckpt.vdb")));
  const CommandRun resumed =
      Train(common + "--resume '" + Path("part.vdb.ckpt.state") + "' --out '" + Path("resumed.vdb") + "'");
  ASSERT_EQ(resumed.exit_code, 0) << resumed.err;
  EXPECT_NE(resumed.err.find("resuming"), std::string::npos);
  const ScaffoldGsModel full = std::get<ScaffoldGsModel>(ReadMapFile(Path("full.vdb")).model);
  const ScaffoldGsModel again = std::get<ScaffoldGsModel>(ReadMapFile(Path("resumed.vdb")).model);
  EXPECT_EQ(full.features, again.features);
  EXPECT_EQ(full.offsets, again.offsets);
  const CommandRun wrong_model = Train("--model 3dgs --iterations 60 --resume '" + Path("part.vdb.ckpt.state") +
                                       "' --out '" + Path("never.vdb") + "'");
  EXPECT_EQ(wrong_model.exit_code, 1);
  EXPECT_NE(wrong_model.err.find("--model scaffold"), std::string::npos) << wrong_model.err;
}

TEST_F(TrainCommandTest, BadInputFailsWithAMessageAndWritesNothing) {
  const std::string out = "--out '" + Path("never.vdb") + "' --iterations 5";
  struct Case {
    std::string args, expected;
  };
  std::ofstream(Path("split_bad.json")) << R"({"train": ["images/9999.png"], "test": []})";
  for (const Case& c : std::vector<Case>{
           {"--model nerf " + out, "--model"},
           {"--init magic " + out, "--init"},
           {"--init points3d " + out, "points3D"},
           {"--test-every 1 " + out, "--test-every"},
           {"--downscale 0.5 " + out, "--downscale"},
           {"--split '" + Path("split_bad.json") + "' " + out, "images/9999.png"},
           {"--split '" + Path("missing.json") + "' " + out, "missing.json"},
           {"--iterations 5 --out /nonexistent/folder/map.vdb", "/nonexistent/folder"},
           {"--resume '" + Path("missing.state") + "' " + out, "missing.state"},
           {"--checkpoint-every -1 " + out, "--checkpoint-every"},
       }) {
    const CommandRun run = Train(c.args);
    EXPECT_EQ(run.exit_code, 1) << c.args;
    EXPECT_NE(run.err.find(c.expected), std::string::npos) << c.args << ": " << run.err;
    EXPECT_FALSE(fs::exists(Path("never.vdb"))) << c.args;
  }
}

}  // namespace
}  // namespace ugs
