// A Scaffold-GS output folder is a map like any other: it renders directly
// and after `ugs-map import` exactly as the neural Gaussians torch decoded
// (the fixtures' expected values) rendered as a plain PLY; inspect reports
// its anchors, MLPs and config; export writes viewer-ready PLYs; a baked
// Scaffold-GS map renders its uncertainty.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "common/numeric_csv.h"
#include "ugs/commands/render_command.h"
#include "ugs/formats/camera_set.h"
#include "ugs/formats/error.h"
#include "ugs/formats/image.h"
#include "ugs/formats/map_file.h"
#include "ugs/formats/map_source.h"
#include "ugs/formats/splat_io.h"
#include "ugs/mapper/bake.h"
#include "ugs/mapper/export.h"
#include "ugs/mapper/import.h"
#include "ugs/mapper/inspect.h"
#include "ugs/render/rasterizer.h"
#include "ugs/render/view_gaussians.h"

namespace ugs {
namespace {

namespace fs = std::filesystem;

fs::path Fixture(const std::string& name) { return fs::path(UGS_SOURCE_DIR) / "tests/fixtures/scaffold_gs" / name; }

// The neural Gaussians torch decoded for a fixture view (expected/view_N.csv:
// element,x,y,z,opacity,scale_x..z,qw..qz,r,g,b) as a raw cloud.
GaussianCloud TorchDecoded(const fs::path& csv) {
  const std::vector<std::vector<double>> rows = test::ReadNumericCsv(csv.string());
  GaussianCloud cloud;
  cloud.resize(rows.size());
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const std::vector<double>& r = rows[i];
    for (int c = 0; c < 3; ++c) {
      cloud.means[3 * i + c] = float(r[1 + c]);
      cloud.log_scales[3 * i + c] = float(std::log(r[5 + c]));
      cloud.sh[3 * i + c] = float((r[12 + c] - 0.5) / kShC0);
    }
    for (int c = 0; c < 4; ++c) cloud.rotations[4 * i + c] = float(r[8 + c]);
    cloud.opacity_logits[i] = float(std::log(r[4] / (1 - r[4])));
  }
  return cloud;
}

double Psnr(const std::vector<float>& a, const std::vector<float>& b) {
  double squared = 0;
  for (std::size_t i = 0; i < a.size(); ++i) squared += (double(a[i]) - b[i]) * (double(a[i]) - b[i]);
  const double mse = squared / double(a.size());
  return mse == 0 ? std::numeric_limits<double>::infinity() : 10 * std::log10(1.0 / mse);
}

// The fixture's three views as a transforms.json.
std::string WriteFixtureViews(const fs::path& folder, const fs::path& out) {
  CameraSet set;
  for (int v = 0; v < 3; ++v) {
    const CameraJson c = ReadCameraJson((folder / "expected" / ("view_" + std::to_string(v) + ".camera.json")).string());
    set.images.push_back(PosedImage{});
    set.images.back().name = "view_" + std::to_string(v) + ".png";
    set.images.back().camera = c.camera;
    set.images.back().cam_from_world = c.cam_from_world;
  }
  WriteTransformsJson(out.string(), set);
  return out.string();
}

class ScaffoldMapTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("ugs_scaffold_map_test_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  RenderCommandOptions RenderOptionsFor(const std::string& map, const std::string& camera, const std::string& out) {
    RenderCommandOptions o;
    o.map_path = map;
    o.camera_path = camera;
    o.output_path = (dir_ / out).string();
    o.near_plane = 0.2;  // Scaffold-GS's prefilter and rasterizer
    return o;
  }

  fs::path dir_;
};

TEST_F(ScaffoldMapTest, FolderAndImportRenderAsTorchsDecodedGaussians) {
  for (const std::string name : {"default", "unite"}) {
    const fs::path folder = Fixture(name), expected = folder / "expected";
    const std::string imported = (dir_ / (name + ".vdb")).string();
    ImportOptions import;
    import.source_path = folder.string();
    import.output_path = imported;
    const ImportReport report = Import(import);
    EXPECT_EQ(report.source_format, "scaffold-gs");
    EXPECT_EQ(report.scaffold_iteration, name == "default" ? 30000 : 7000);  // the highest present
    for (int v = 0; v < 3; ++v) {
      const std::string camera = (expected / ("view_" + std::to_string(v) + ".camera.json")).string();
      RunRenderCommand(RenderOptionsFor(folder.string(), camera, "folder.exr"));
      RunRenderCommand(RenderOptionsFor(imported, camera, "imported.exr"));
      const CameraJson view = ReadCameraJson(camera);
      RenderOptions render;
      render.near_plane = 0.2;
      const RenderResult torch = Render(TorchDecoded(expected / ("view_" + std::to_string(v) + ".csv")), view.camera,
                                        view.cam_from_world, render);
      int width = 0, height = 0;
      const std::vector<ExrChannel> from_folder = ReadExr((dir_ / "folder.exr").string(), &width, &height);
      const std::vector<ExrChannel> from_import = ReadExr((dir_ / "imported.exr").string(), &width, &height);
      ASSERT_EQ(from_folder.size(), from_import.size());
      for (std::size_t c = 0; c < from_folder.size(); ++c)
        EXPECT_EQ(from_folder[c].values, from_import[c].values) << name << " view " << v << " " << from_folder[c].name;
      // The colour planes (EXR keeps them sorted by name: B, G, R first).
      std::vector<float> rgb;
      for (const char* plane : {"R", "G", "B"})
        for (const ExrChannel& c : from_folder)
          if (c.name == plane) rgb.insert(rgb.end(), c.values.begin(), c.values.end());
      std::vector<float> torch_rgb;
      for (int c = 0; c < 3; ++c)
        for (std::size_t p = 0; p < torch.alpha.size(); ++p) torch_rgb.push_back(torch.rgb[3 * p + c]);
      EXPECT_GE(Psnr(rgb, torch_rgb), 60.0) << name << " view " << v;
    }
  }
}

TEST_F(ScaffoldMapTest, InspectReportsAnchorsMlpsAndConfig) {
  const nlohmann::json folder = nlohmann::json::parse(InspectMap(Fixture("full").string()));
  EXPECT_EQ(folder["format"], "scaffold-gs");
  EXPECT_EQ(folder["model"], "scaffold-gs");
  EXPECT_EQ(folder["iteration"], 30000);
  EXPECT_EQ(folder["offsets_per_anchor"], 5);
  EXPECT_EQ(folder["config"]["feat_dim"], 16);
  EXPECT_EQ(folder["config"]["use_feat_bank"], true);
  EXPECT_EQ(folder["mlps"]["color"]["input"], 16 + 3 + 1 + 8);
  EXPECT_EQ(folder["mlps"]["feature_bank"]["output"], 3);
  EXPECT_EQ(folder["neural_gaussians"], folder["anchors"].get<int>() * 5);
  EXPECT_TRUE(folder["kept_fraction"].is_null());
  EXPECT_GT(folder["appearance_embeddings"].get<int>(), 0);

  InspectOptions with_views;
  with_views.cameras_path = WriteFixtureViews(Fixture("default"), dir_ / "views.json");
  const nlohmann::json measured = nlohmann::json::parse(InspectMap(Fixture("default").string(), with_views));
  ASSERT_TRUE(measured["kept_fraction"].is_object());
  EXPECT_EQ(measured["kept_fraction"]["views"], 3);
  EXPECT_GT(measured["kept_fraction"]["mean"].get<double>(), 0.0);
  EXPECT_LE(measured["kept_fraction"]["max"].get<double>(), 1.0);

  ImportOptions import;
  import.source_path = Fixture("full").string();
  import.output_path = (dir_ / "full.vdb").string();
  Import(import);
  const nlohmann::json map = nlohmann::json::parse(InspectMap(import.output_path));
  EXPECT_EQ(map["format"], "ugs-map");
  EXPECT_EQ(map["model"], "scaffold-gs");
  EXPECT_EQ(map["anchors"], folder["anchors"]);
  EXPECT_EQ(map["format_version"], kMapFormatVersion);
  EXPECT_TRUE(map["uncertainty"].is_null());
  EXPECT_EQ(map["provenance"]["created_by"], "ugs-map import");
}

TEST_F(ScaffoldMapTest, ExportAtOneViewIsTheDecodedCloudAndMergedExportsRenderClose) {
  const fs::path folder = Fixture("default");
  const std::string camera = (folder / "expected" / "view_1.camera.json").string();
  ExportOptions one;
  one.map_path = folder.string();
  one.camera_path = camera;
  one.near_plane = 0.2;
  one.output_path = (dir_ / "one.ply").string();
  const ExportReport report = Export(one);
  const GaussianCloud exported = ReadInriaPly(one.output_path);
  const UncertaintyMap map = ReadMapSource(folder.string());
  const CameraJson view = ReadCameraJson(camera);
  ViewGaussians decoded;
  ScaffoldDecodeOptions decode;
  decode.near_plane = 0.2;
  decoded.Update(map.model, view.camera, view.cam_from_world, decode);
  EXPECT_EQ(report.num_gaussians, decoded.cloud().size());
  EXPECT_EQ(exported.means, decoded.cloud().means);
  EXPECT_EQ(exported.sh, decoded.cloud().sh);

  // Merged over the three views with SH degree 1: every Gaussian kept
  // somewhere, means exact; renders close to the per-view decoding.
  const std::string cameras = WriteFixtureViews(folder, dir_ / "transforms.json");
  const CameraSet set = ReadTransformsJson(cameras);
  ExportOptions merged = one;
  merged.camera_path.clear();
  merged.cameras_path = cameras;
  merged.sh_degree = 1;
  merged.output_path = (dir_ / "merged.ply").string();
  const ExportReport merged_report = Export(merged);
  EXPECT_EQ(merged_report.sh_degree, 1);
  EXPECT_GE(merged_report.num_gaussians, report.num_gaussians);
  const GaussianCloud all = ReadInriaPly(merged.output_path);
  EXPECT_EQ(all.sh_degree, 1);
  RenderOptions render;
  render.near_plane = 0.2;
  for (const PosedImage& v : set.images) {
    decoded.Update(map.model, v.camera, v.cam_from_world, decode);
    const RenderResult a = Render(decoded.cloud(), v.camera, v.cam_from_world, render);
    const RenderResult b = Render(all, v.camera, v.cam_from_world, render);
    EXPECT_GE(Psnr(a.rgb, b.rgb), 25.0) << v.name;
  }
}

TEST_F(ScaffoldMapTest, BakedScaffoldMapsRenderTheirUncertainty) {
  const fs::path folder = Fixture("full");
  BakeOptions bake;
  bake.map_path = folder.string();
  bake.cameras_path = WriteFixtureViews(folder, dir_ / "views.json");
  bake.output_path = (dir_ / "baked.vdb").string();
  bake.fisher_csv_path = (dir_ / "fisher.csv").string();
  const BakeReport report = Bake(bake);
  EXPECT_EQ(report.model, "scaffold-gs");
  EXPECT_EQ(report.parameter_groups, (std::vector<std::string>{"offset", "feature"}));
  ASSERT_EQ(report.fisher_csv_paths.size(), 2u);
  EXPECT_TRUE(fs::exists(dir_ / "fisher_offsets.csv"));
  EXPECT_TRUE(fs::exists(dir_ / "fisher_features.csv"));
  const UncertaintyMap map = ReadMapFile(bake.output_path);
  ASSERT_EQ(map.uncertainty.size(), NumElements(map.model));
  EXPECT_GT(map.provenance.kept_fraction, 0.0);
  EXPECT_EQ(map.provenance.parameter_set, "offset,feature");
  // The offsets CSV's x,y,z of element e and the features CSV's row of its
  // anchor give back the baked value: the definition in docs/uncertainty.md.
  const std::vector<std::vector<double>> offsets = test::ReadNumericCsv((dir_ / "fisher_offsets.csv").string());
  const std::vector<std::vector<double>> features = test::ReadNumericCsv((dir_ / "fisher_features.csv").string());
  const int k = std::get<ScaffoldGsModel>(map.model).config.n_offsets;
  ASSERT_EQ(offsets.size(), map.uncertainty.size());
  for (std::size_t e = 0; e < offsets.size(); e += 7) {
    double u = 0;
    for (int c = 0; c < 3; ++c) u += 1.0 / (offsets[e][2 + c] + bake.lambda);
    const std::vector<double>& row = features[e / k];
    for (std::size_t f = 1; f < row.size(); ++f) u += 1.0 / (row[f] + bake.lambda);
    EXPECT_NEAR(map.uncertainty[e], u, 1e-5 * u) << "element " << e;
  }

  RenderCommandOptions render = RenderOptionsFor(bake.output_path, (folder / "expected" / "view_1.camera.json").string(),
                                                 "baked.exr");
  render.colormap = true;
  const RenderCommandReport rendered = RunRenderCommand(render);
  EXPECT_TRUE(fs::exists(rendered.colormap_path));
  int width = 0, height = 0;
  bool found = false;
  for (const ExrChannel& c : ReadExr(render.output_path, &width, &height)) {
    if (c.name != "uncertainty") continue;
    found = true;
    EXPECT_GT(*std::max_element(c.values.begin(), c.values.end()), 0.0f);
  }
  EXPECT_TRUE(found);
  const nlohmann::json summary = nlohmann::json::parse(InspectMap(bake.output_path));
  EXPECT_DOUBLE_EQ(summary["kept_fraction"]["mean"].get<double>(), map.provenance.kept_fraction);
}

TEST_F(ScaffoldMapTest, BadSourcesAreOneLineErrorsNamingTheFile) {
  EXPECT_THROW(ReadMapSource((dir_ / "missing").string()), FormatError);
  try {
    ReadMapSource(dir_.string());  // a folder, not a checkpoint
    FAIL();
  } catch (const FormatError& e) {
    EXPECT_NE(std::string(e.what()).find("not a Scaffold-GS output folder"), std::string::npos) << e.what();
  }
  ExportOptions no_view;
  no_view.map_path = Fixture("default").string();
  no_view.output_path = (dir_ / "x.ply").string();
  EXPECT_THROW(Export(no_view), std::invalid_argument);
  no_view.sh_degree = 2;
  no_view.camera_path = "c.json";
  EXPECT_NE(no_view.Validate().find("--sh-degree"), std::string::npos);
  ImportOptions self;
  self.source_path = self.output_path = (dir_ / "same.vdb").string();
  std::ofstream(self.source_path) << "x";
  EXPECT_NE(self.Validate().find("is the source itself"), std::string::npos);
}

}  // namespace
}  // namespace ugs
