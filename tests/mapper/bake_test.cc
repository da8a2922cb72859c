#include "ugs/mapper/bake.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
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

  // The CSV holds one row per Gaussian with every raw parameter's
  // information, non-negative (a sum of squares).
  std::ifstream csv(options.fisher_csv_path);
  std::string line;
  std::getline(csv, line);
  EXPECT_EQ(line.rfind("index,mean_x,mean_y,mean_z,", 0), 0u);
  std::size_t rows = 0;
  while (std::getline(csv, line)) {
    std::stringstream row(line);
    std::string cell;
    std::getline(row, cell, ',');
    EXPECT_EQ(std::stoul(cell), rows);
    while (std::getline(row, cell, ',')) ASSERT_GE(std::stod(cell), 0.0) << line;
    ++rows;
  }
  EXPECT_EQ(rows, scene_.clean.size());
  // u = sum of three 1 / (H + lambda) with H >= 0: at most 3 / lambda, which
  // exactly the Gaussians no view constrains keep.
  for (float u : map.uncertainty) ASSERT_LE(u, 3.0f / options.lambda * (1 + 1e-6f));

  const nlohmann::json summary = nlohmann::json::parse(InspectMap(options.output_path));
  EXPECT_EQ(summary["format"], "ugs-map");
  EXPECT_EQ(summary["count"], scene_.clean.size());
  EXPECT_TRUE(summary["uncertainty"].contains("p50"));
  std::size_t histogram_total = summary["uncertainty_histogram"]["zeros"];
  for (std::size_t count : summary["uncertainty_histogram"]["counts"]) histogram_total += count;
  EXPECT_EQ(histogram_total, scene_.clean.size());
  EXPECT_EQ(summary["provenance"]["num_views"], 12);
}

// The mean Fisher information of one isotropic Gaussian on a camera's
// optical axis, in closed form (docs/fisher.md, docs/renderer.md): with the
// black background and T = 1 the rendered channel is f_c = colour_c alpha,
// alpha = o exp(-r^2 / (2 s2)), s2 = (f s / z)^2 + 0.3 (the EWA covariance
// is isotropic there and, to first order, does not change with a sideways
// move), so per pixel at offset (dx, dy) from the mean
//   d f_c / dX = -colour_c alpha dx / s2 * f / z      (sideways, camera x)
//   d f_c / dZ = colour_c alpha r^2 / (2 s2^2) * (-2 s^2 f^2 / z^3)  (depth)
// summed squared over the pixels the renderer blends (alpha >= 1/255; with
// o = 0.3 that disc lies inside the 3-sigma square). Two views with axis-
// aligned rotations: world x, y, z are camera (x, y, z) in the first and
// (-z, y, x) in the second, so each world axis gets one sideways and one
// depth or two sideways terms, and no cross terms arise.
struct AxisInformation {
  double sideways_x = 0, sideways_y = 0, depth = 0;
};

AxisInformation OnAxisInformation(const PinholeCamera& camera, double z, double s, double opacity,
                                  const double colour[3]) {
  const double f = camera.fx, s2 = std::pow(f * s / z, 2) + 0.3;
  double colour_sq = 0.0;
  for (int c = 0; c < 3; ++c) colour_sq += colour[c] * colour[c];
  AxisInformation h;
  for (int y = 0; y < camera.height; ++y) {
    for (int x = 0; x < camera.width; ++x) {
      const double dx = camera.cx - x, dy = camera.cy - y, r2 = dx * dx + dy * dy;
      const double alpha = opacity * std::exp(-0.5 * r2 / s2);
      // A pixel this close to the 1/255 skip could go either way in float.
      EXPECT_GT(std::abs(alpha * 255.0 - 1.0), 1e-4) << x << "," << y;
      if (alpha < 1.0 / 255.0) continue;
      h.sideways_x += colour_sq * std::pow(alpha * dx / s2 * f / z, 2);
      h.sideways_y += colour_sq * std::pow(alpha * dy / s2 * f / z, 2);
      h.depth += colour_sq * std::pow(alpha * r2 / (2 * s2 * s2) * (-2 * s * s * f * f / (z * z * z)), 2);
    }
  }
  return h;
}

TEST_F(BakeTest, OneGaussianOnTheAxesOfTwoViewsHasTheClosedFormUncertainty) {
  const double z = 2.0, s = 0.05, opacity = 0.3, colour[3] = {0.3, 0.6, 0.9};
  GaussianCloud cloud;
  cloud.resize(1);
  cloud.means = {0.f, 0.f, static_cast<float>(z)};
  cloud.log_scales.assign(3, static_cast<float>(std::log(s)));
  cloud.rotations = {1.f, 0.f, 0.f, 0.f};
  cloud.opacity_logits[0] = static_cast<float>(std::log(opacity / (1 - opacity)));
  for (int c = 0; c < 3; ++c) cloud.sh[c] = static_cast<float>((colour[c] - 0.5) / kShC0);
  PosedImage front;
  front.name = "front.png";
  front.camera.width = 64;
  front.camera.height = 48;
  front.camera.fx = front.camera.fy = 100.0;
  front.camera.cx = 31.5;
  front.camera.cy = 23.5;
  PosedImage side = front;  // at (2, 0, 2) looking along world -x: camera (x, y, z) = world (z, y, -x)
  side.name = "side.png";
  Eigen::Matrix3d rotation;
  rotation << 0, 0, 1, 0, 1, 0, -1, 0, 0;
  side.cam_from_world = Rigid3d(Eigen::Quaterniond(rotation), Eigen::Vector3d(-2, 0, 2));
  CameraSet views;
  views.images = {front, side};
  BakeOptions options = Options();
  WriteInriaPly(options.map_path, cloud);
  WriteTransformsJson(options.cameras_path, views);
  options.fisher_csv_path = (dir_ / "fisher.csv").string();
  Bake(options);

  const AxisInformation h = OnAxisInformation(front.camera, z, s, opacity, colour);
  const double expected[3] = {h.sideways_x + h.depth, h.sideways_y + h.sideways_y, h.depth + h.sideways_x};
  std::ifstream csv(options.fisher_csv_path);
  std::string line;
  std::getline(csv, line);
  std::getline(csv, line);
  std::stringstream row(line);
  std::string cell;
  std::getline(row, cell, ',');
  double u = 0.0;
  for (int k = 0; k < 3; ++k) {
    std::getline(row, cell, ',');
    EXPECT_NEAR(std::stod(cell), expected[k], 1e-4 * expected[k]) << "mean " << k;
    u += 1.0 / (expected[k] + options.lambda);
  }
  const UncertaintyMap map = ReadMapFile(options.output_path);
  ASSERT_EQ(map.uncertainty.size(), 1u);
  EXPECT_NEAR(map.uncertainty[0], u, 1e-4 * u);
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
  options.width = 1000000;  // would render gigapixel Fisher views
  EXPECT_NE(options.Validate().find("--width must be in [0, 16384]"), std::string::npos);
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

// The retrieval index: renders of the map at the training poses where the
// camera set has no photos on disk (this one has none), one view per
// training view with its pose, and the views' own photos when asked for by
// name, an error when they are missing.
TEST_F(BakeTest, TheRetrievalIndexIsOfRendersWhereThereAreNoPhotos) {
  BakeOptions options = Options();
  options.retrieval.vlad.num_words = 4;
  options.retrieval.vlad.working_width = 160;
  const BakeReport report = Bake(options);
  ASSERT_EQ(report.retrieval_source, "renders") << report.retrieval_skipped;
  const RetrievalIndex index = ReadMapFile(options.output_path).retrieval;
  ASSERT_EQ(index.views.size(), 12u);
  EXPECT_EQ(index.source, "renders");
  EXPECT_EQ(index.num_words, 4);
  const CameraSet cameras = ReadTransformsJson(cameras_path_);  // the poses as the bake read them
  for (std::size_t v = 0; v < index.views.size(); ++v) {
    EXPECT_EQ(index.views[v].name, cameras.images[v].name);
    EXPECT_EQ(index.views[v].cam_from_world.translation, cameras.images[v].cam_from_world.translation);
    EXPECT_EQ(index.views[v].camera.width, 160);
  }
  EXPECT_EQ(report.retrieval_bytes, index.stored_bytes());
  EXPECT_NE(DescribeBakeReport(options, report).find("retrieval index of 12 views (renders"), std::string::npos);

  options.retrieval.source = "photos";
  try {
    Bake(options);
    FAIL() << "baked with photos that do not exist";
  } catch (const FormatError& e) {
    EXPECT_NE(std::string(e.what()).find(scene_.training_views.images[0].image_path), std::string::npos) << e.what();
  }
  options.retrieval.source = "none";
  EXPECT_EQ(Bake(options).retrieval_source, "none");
  EXPECT_TRUE(ReadMapFile(options.output_path).retrieval.empty());
  options.retrieval.source = "video";
  EXPECT_NE(options.Validate().find("retrieval source \"video\""), std::string::npos);
}

TEST_F(BakeTest, AnIndexTheViewsCannotGiveIsReportedNotFatalByDefault) {
  BakeOptions options = Options();
  // 16 x 12 renders: below the 16-pixel side features need, so none at all.
  options.retrieval.vlad.working_width = 16;
  options.retrieval.vlad.num_words = 8;
  const BakeReport report = Bake(options);
  EXPECT_EQ(report.retrieval_source, "none");
  EXPECT_NE(report.retrieval_skipped.find("gave 0 features, fewer than num_words 8"), std::string::npos) << report.retrieval_skipped;
  EXPECT_TRUE(ReadMapFile(options.output_path).retrieval.empty());
  options.retrieval.source = "renders";
  EXPECT_THROW(Bake(options), std::invalid_argument);
}

}  // namespace
}  // namespace ugs
