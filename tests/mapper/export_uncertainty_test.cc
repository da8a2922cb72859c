// ugs-map export --color-by uncertainty: the colour map, its ends and
// counts, the flat colours written into the PLY, the scale beside it, and
// the refusals (an unbaked map, options that exclude each other).
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "ugs/formats/image.h"
#include "ugs/formats/map_file.h"
#include "ugs/formats/splat_io.h"
#include "ugs/mapper/export.h"
#include "ugs/mapper/uncertainty_colours.h"

namespace ugs {
namespace {

namespace fs = std::filesystem;

void ExpectColour(const float* rgb, const std::array<float, 3>& expected, double tolerance = 1e-6) {
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(rgb[c], expected[c], tolerance) << "channel " << c;
}

TEST(UncertaintyColoursTest, ViridisEndsAreMatplotlibs) {
  // matplotlib's viridis at 0 and 1: #440154 and #fde725 (to 8 bits).
  ExpectColour(Viridis(0).data(), {0x44 / 255.f, 0x01 / 255.f, 0x54 / 255.f}, 1.5 / 255);
  ExpectColour(Viridis(1).data(), {0xfd / 255.f, 0xe7 / 255.f, 0x25 / 255.f}, 1.5 / 255);
  ExpectColour(Viridis(-3).data(), Viridis(0));  // clamped
  ExpectColour(Viridis(NAN).data(), Viridis(0));
  // Perceptual: its lightness rises monotonically (green channel here).
  for (int i = 1; i <= 20; ++i) EXPECT_GT(Viridis(i / 20.0)[1], Viridis((i - 1) / 20.0)[1]) << i;
}

TEST(UncertaintyColoursTest, LogScaleBetweenPercentilesAndUnconstrainedInRed) {
  const std::vector<float> uncertainty = {1e-3f, 1e-2f, 1e-1f, 1.f, 10.f};
  const std::vector<float> information = {5, 4, 3, 2, 0};
  UncertaintyColourOptions options;
  options.low_percentile = 0;
  options.high_percentile = 100;
  std::vector<float> rgb;
  const UncertaintyColourScale scale = ColourByUncertainty(uncertainty, information, options, &rgb);
  EXPECT_NEAR(scale.log10_min, -3, 1e-6);  // over the constrained four: 10 is not
  EXPECT_NEAR(scale.log10_max, 0, 1e-6);
  EXPECT_EQ(scale.num_unconstrained, 1u);
  EXPECT_EQ(scale.num_below + scale.num_above, 0u);
  ASSERT_EQ(rgb.size(), 15u);
  ExpectColour(&rgb[0], Viridis(0), 1e-5);
  ExpectColour(&rgb[3], Viridis(1.0 / 3), 1e-5);
  ExpectColour(&rgb[6], Viridis(2.0 / 3), 1e-5);
  ExpectColour(&rgb[9], Viridis(1), 1e-5);
  ExpectColour(&rgb[12], {1, 0, 0});
  ASSERT_EQ(scale.stops.size(), 11u);
  ExpectColour(scale.stops[5].data(), Viridis(0.5));

  // Without information every Gaussian is constrained.
  const UncertaintyColourScale all = ColourByUncertainty(uncertainty, {}, options, &rgb);
  EXPECT_EQ(all.num_unconstrained, 0u);
  EXPECT_NEAR(all.log10_max, 1, 1e-6);
}

TEST(UncertaintyColoursTest, DefaultPercentilesClampTheTails) {
  std::vector<float> uncertainty;
  for (int i = 0; i < 1001; ++i) uncertainty.push_back(std::pow(10.f, -4 + 4 * i / 1000.f));
  std::vector<float> rgb;
  const UncertaintyColourScale scale = ColourByUncertainty(uncertainty, {}, UncertaintyColourOptions{}, &rgb);
  EXPECT_NEAR(scale.log10_min, -4 + 4 * 0.02, 1e-3);
  EXPECT_NEAR(scale.log10_max, -4 + 4 * 0.98, 1e-3);
  EXPECT_NEAR(double(scale.num_below), 20, 1);
  EXPECT_NEAR(double(scale.num_above), 20, 1);
  ExpectColour(&rgb[0], Viridis(0));
  ExpectColour(&rgb[3 * 1000], Viridis(1));
}

TEST(UncertaintyColoursTest, OneValueEverywhereIsTheMiddleOfADecade) {
  std::vector<float> rgb;
  const UncertaintyColourScale scale = ColourByUncertainty({0.5f, 0.5f}, {}, UncertaintyColourOptions{}, &rgb);
  EXPECT_NEAR(scale.log10_max - scale.log10_min, 1, 1e-9);
  ExpectColour(&rgb[0], Viridis(0.5), 1e-5);
}

TEST(UncertaintyColoursTest, BadInputIsRefused) {
  std::vector<float> rgb;
  UncertaintyColourOptions reversed;
  reversed.low_percentile = 90;
  reversed.high_percentile = 10;
  EXPECT_NE(reversed.Validate().find("percentiles"), std::string::npos);
  EXPECT_THROW(ColourByUncertainty({1.f}, {}, reversed, &rgb), std::invalid_argument);
  EXPECT_THROW(ColourByUncertainty({}, {}, UncertaintyColourOptions{}, &rgb), std::invalid_argument);
  EXPECT_THROW(ColourByUncertainty({1.f, 2.f}, {1.f}, UncertaintyColourOptions{}, &rgb), std::invalid_argument);
}

class ExportUncertaintyTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("ugs_export_uncertainty_test_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
    // Four Gaussians in a row, the last never constrained.
    UncertaintyMap map;
    GaussianCloud& cloud = map.model.emplace<GaussianCloud>();
    cloud.sh_degree = 1;
    cloud.resize(4);
    for (int i = 0; i < 4; ++i) {
      cloud.means[3 * i] = float(i);
      cloud.rotations[4 * i] = 1;
      for (int c = 0; c < 3; ++c) cloud.log_scales[3 * i + c] = -3;
      cloud.opacity_logits[i] = 2;
      for (int k = 0; k < 4 * 3; ++k) cloud.sh[12 * i + k] = 0.1f * k;
    }
    map.uncertainty = {1e-2f, 1e-1f, 1.f, 5.f};
    map.information = {3, 2, 1, 0};
    baked_ = (dir_ / "baked.vdb").string();
    WriteMapFile(baked_, map);
    plain_ = (dir_ / "plain.ply").string();
    WriteInriaPly(plain_, cloud);
  }
  void TearDown() override { fs::remove_all(dir_); }

  fs::path dir_;
  std::string baked_, plain_;
};

TEST_F(ExportUncertaintyTest, WritesFlatColoursAndTheScaleBeside) {
  ExportOptions options;
  options.map_path = baked_;
  options.output_path = (dir_ / "coloured.ply").string();
  options.color_by = "uncertainty";
  options.colours.low_percentile = 0;
  options.colours.high_percentile = 100;
  const ExportReport report = Export(options);
  ASSERT_TRUE(report.colour_scale);
  EXPECT_EQ(report.colour_scale->num_unconstrained, 1u);
  EXPECT_NE(DescribeExportReport(options, report).find("coloured by uncertainty"), std::string::npos);

  const GaussianCloud written = ReadInriaPly(options.output_path);
  ASSERT_EQ(written.size(), 4u);
  EXPECT_EQ(written.sh_degree, 0);
  const std::vector<std::array<float, 3>> expected = {Viridis(0), Viridis(0.5), Viridis(1), {1, 0, 0}};
  for (int i = 0; i < 4; ++i) {
    EXPECT_FLOAT_EQ(written.means[3 * i], float(i));  // geometry as it was
    EXPECT_FLOAT_EQ(written.opacity_logits[i], 2.f);
    std::array<float, 3> rgb;
    for (int c = 0; c < 3; ++c) rgb[c] = float(0.5 + kShC0 * written.sh[3 * i + c]);
    ExpectColour(rgb.data(), expected[i], 1e-5);
  }

  std::ifstream in(UncertaintyScaleJsonPath(options.output_path));
  ASSERT_TRUE(in) << UncertaintyScaleJsonPath(options.output_path);
  const nlohmann::json j = nlohmann::json::parse(in);
  EXPECT_EQ(j["format"], "ugs-uncertainty-colours");
  EXPECT_EQ(j["colour_map"], "viridis");
  EXPECT_NEAR(j["uncertainty_min"].get<double>(), 1e-2, 1e-8);
  EXPECT_NEAR(j["uncertainty_max"].get<double>(), 1.0, 1e-6);
  EXPECT_EQ(j["num_unconstrained"], 1);
  EXPECT_EQ(j["stops"].size(), 11u);
  const Image bar = ReadImage(UncertaintyScalePngPath(options.output_path));
  EXPECT_EQ(bar.width, 640);
  EXPECT_EQ(bar.channels, 3);
}

TEST_F(ExportUncertaintyTest, MapColoursStayByDefault) {
  ExportOptions options;
  options.map_path = baked_;
  options.output_path = (dir_ / "as_is.ply").string();
  const ExportReport report = Export(options);
  EXPECT_FALSE(report.colour_scale);
  EXPECT_EQ(ReadInriaPly(options.output_path).sh_degree, 1);
  EXPECT_FALSE(fs::exists(UncertaintyScaleJsonPath(options.output_path)));
}

TEST_F(ExportUncertaintyTest, RefusesAMapWithoutUncertaintyAndExclusiveOptions) {
  ExportOptions options;
  options.map_path = plain_;
  options.output_path = (dir_ / "x.ply").string();
  options.color_by = "uncertainty";
  try {
    Export(options);
    ADD_FAILURE() << "no throw for an unbaked map";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find(plain_), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("no baked uncertainty"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(options.output_path));

  options.map_path = baked_;
  options.color_by = "heat";
  EXPECT_NE(options.Validate().find("\"heat\""), std::string::npos);
  options.color_by = "uncertainty";
  options.cameras_path = "views.json";
  options.sh_degree = 2;
  EXPECT_NE(options.Validate().find("exclude each other"), std::string::npos);
}

}  // namespace
}  // namespace ugs
