#include "ugs/mapper/bake.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <nlohmann/json.hpp>

#include "ugs/formats/camera_set.h"
#include "ugs/formats/error.h"
#include "ugs/formats/image.h"
#include "ugs/formats/map_file.h"
#include "ugs/formats/splat_io.h"
#include "ugs/mapper/inspect.h"
#include "ugs/mapper/synth_scene.h"
#include "ugs/commands/render_command.h"
#include "ugs/render/render_output.h"

namespace ugs {
namespace {

namespace fs = std::filesystem;

class BakeTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("ugs_bake_test_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
    SynthSceneOptions options = SynthSceneOptions::Small();
    options.gaussian_spacing = 0.12;  // a few thousand Gaussians
    options.width = 160;
    options.height = 120;
    options.num_training_views = 12;
    options.num_query_views = 2;
    scene_ = MakeSynthScene(options);
    map_path_ = (dir_ / "map.ply").string();
    cameras_path_ = (dir_ / "train.json").string();
    WriteInriaPly(map_path_, scene_.clean);
    WriteTransformsJson(cameras_path_, scene_.training_views);
  }
  void TearDown() override { fs::remove_all(dir_); }

  BakeOptions Options() const {
    BakeOptions options;
    options.map_path = map_path_;
    options.cameras_path = cameras_path_;
    options.output_path = (dir_ / "map.vdb").string();
    options.width = 0;
    return options;
  }

  fs::path dir_;
  SynthScene scene_;
  std::string map_path_, cameras_path_;
};

TEST_F(BakeTest, WritesAMapWhoseUncertaintyIsTheDampedInverseFisher) {
  BakeOptions options = Options();
  options.fisher_csv_path = (dir_ / "fisher.csv").string();
  const BakeReport report = Bake(options);
  EXPECT_EQ(report.num_gaussians, scene_.clean.size());
  EXPECT_EQ(report.num_views, 12);

  const UncertaintyMap map = ReadMapFile(options.output_path);
  ASSERT_EQ(map.uncertainty.size(), scene_.clean.size());
  EXPECT_EQ(std::get<GaussianCloud>(map.model).means, scene_.clean.means);
  EXPECT_EQ(map.provenance.num_views, 12);
  EXPECT_EQ(map.provenance.parameter_set, "mean");
  EXPECT_EQ(map.provenance.source_format, "3dgs-ply");

  // The CSV's mean columns reproduce the baked values.
  std::ifstream csv(options.fisher_csv_path);
  std::string line;
  std::getline(csv, line);
  EXPECT_EQ(line.rfind("index,mean_x,mean_y,mean_z,", 0), 0u);
  std::size_t checked = 0;
  while (std::getline(csv, line) && checked < 50) {
    std::stringstream row(line);
    std::string cell;
    std::getline(row, cell, ',');
    const std::size_t index = std::stoul(cell);
    double expected = 0;
    for (int k = 0; k < 3; ++k) {
      std::getline(row, cell, ',');
      expected += 1.0 / (std::stod(cell) + options.lambda);
    }
    EXPECT_NEAR(map.uncertainty[index], expected, 1e-5 * expected);
    ++checked;
  }
  EXPECT_EQ(checked, 50u);

  const nlohmann::json summary = nlohmann::json::parse(InspectMap(options.output_path));
  EXPECT_EQ(summary["format"], "ugs-map");
  EXPECT_EQ(summary["count"], scene_.clean.size());
  EXPECT_TRUE(summary["uncertainty"].contains("p50"));
  std::size_t histogram_total = summary["uncertainty_histogram"]["zeros"];
  for (std::size_t count : summary["uncertainty_histogram"]["counts"]) histogram_total += count;
  EXPECT_EQ(histogram_total, scene_.clean.size());
  EXPECT_EQ(summary["provenance"]["num_views"], 12);
}

TEST_F(BakeTest, RenderOfABakedMapWritesUncertaintyAndItsColourMap) {
  Bake(Options());
  CameraJson camera{scene_.query_views.images[0].camera, scene_.query_views.images[0].cam_from_world};
  const std::string camera_path = (dir_ / "camera.json").string();
  WriteCameraJson(camera_path, camera);
  RenderCommandOptions render;
  render.map_path = Options().output_path;
  render.camera_path = camera_path;
  render.output_path = (dir_ / "view.exr").string();
  render.colormap = true;
  const RenderCommandReport report = RunRenderCommand(render);
  EXPECT_EQ(report.map_format, "ugs-map");
  int width = 0, height = 0;
  const std::vector<ExrChannel> channels = ReadExr(render.output_path, &width, &height);
  const auto uncertainty = std::find_if(channels.begin(), channels.end(),
                                        [](const ExrChannel& c) { return c.name == "uncertainty"; });
  ASSERT_NE(uncertainty, channels.end());
  EXPECT_GT(*std::max_element(uncertainty->values.begin(), uncertainty->values.end()), 0.f);
  const Image colour_map = ReadImage(ColormapPath(render.output_path));
  EXPECT_EQ(colour_map.width, width);

  render.map_path = map_path_;  // a plain splat file has no uncertainty
  EXPECT_THROW(RunRenderCommand(render), std::invalid_argument);
}

TEST_F(BakeTest, RejectsBadOptions) {
  BakeOptions options = Options();
  options.parameter_groups = {"mean", "velocity"};
  EXPECT_NE(options.Validate().find("velocity"), std::string::npos);
  options = Options();
  options.lambda = 0;
  EXPECT_NE(options.Validate().find("--lambda"), std::string::npos);
  options = Options();
  options.output = "normals";
  EXPECT_NE(options.Validate().find("normals"), std::string::npos);
  options = Options();
  options.cameras_path = (dir_ / "missing.json").string();
  EXPECT_THROW(Bake(options), FormatError);
}

// --split: only the split's training views are baked; the same as baking a
// camera file holding just those views.
TEST_F(BakeTest, SplitBakesItsTrainingViewsOnly) {
  const std::string a = scene_.training_views.images[3].name, b = scene_.training_views.images[7].name;
  const std::string test = scene_.training_views.images[5].name;
  BakeOptions options = Options();
  options.split_path = (dir_ / "split.json").string();
  std::ofstream(options.split_path) << "{\"train\": [\"" << a << "\", \"" << b << "\"], \"test\": [\"" << test
                                    << "\"]}";
  const BakeReport report = Bake(options);
  EXPECT_EQ(report.num_views, 2);
  const std::vector<float> split_baked = ReadMapFile(options.output_path).uncertainty;

  CameraSet two;
  two.images = {scene_.training_views.images[3], scene_.training_views.images[7]};
  BakeOptions direct = Options();
  direct.cameras_path = (dir_ / "two.json").string();
  direct.output_path = (dir_ / "two.vdb").string();
  WriteTransformsJson(direct.cameras_path, two);
  Bake(direct);
  EXPECT_EQ(split_baked, ReadMapFile(direct.output_path).uncertainty);

  std::ofstream(options.split_path) << R"({"train": ["no_such_view.png"], "test": []})";
  try {
    Bake(options);
    FAIL() << "no throw";
  } catch (const FormatError& e) {
    EXPECT_NE(std::string(e.what()).find("no_such_view.png"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace ugs
