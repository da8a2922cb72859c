// The render-to-file layer shared by ugs-map and ugs-loc
// (localizer/include/ugs/render/render_output.h).
#include "ugs/commands/render_command.h"
#include "ugs/render/render_output.h"

#include <gtest/gtest.h>

namespace ugs {
namespace {

RenderResult TinyResult(int num_extra) {
  RenderResult r;
  r.width = 3;
  r.height = 2;
  const std::size_t n = 6;
  for (std::size_t p = 0; p < n; ++p) {
    r.rgb.insert(r.rgb.end(), {0.1f * p, 0.2f, 0.3f});
    r.alpha.push_back(0.5f);
    r.depth.push_back(1.0f + p);
    r.depth_median.push_back(2.0f + p);
    r.n_contrib.push_back(uint32_t(10 + p));
  }
  r.num_extra = num_extra;
  for (std::size_t p = 0; p < n; ++p)
    for (int e = 0; e < num_extra; ++e) r.extra.push_back(100.f * e + p);
  return r;
}

TEST(RenderOutputTest, KindFromExtension) {
  EXPECT_EQ(RenderFileKindFromPath("a/b.png"), RenderFileKind::kPng);
  EXPECT_EQ(RenderFileKindFromPath("B.PNG"), RenderFileKind::kPng);
  EXPECT_EQ(RenderFileKindFromPath("c.exr"), RenderFileKind::kExr);
  try {
    RenderFileKindFromPath("out/render.jpg");
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("out/render.jpg"), std::string::npos);
  }
  EXPECT_THROW(RenderFileKindFromPath("no_extension"), std::invalid_argument);
}

TEST(RenderOutputTest, ExrChannelsAreNamedAndPlanar) {
  const RenderResult r = TinyResult(2);
  const std::vector<ExrChannel> channels = RenderResultToExrChannels(r);
  std::vector<std::string> names;
  for (const ExrChannel& c : channels) names.push_back(c.name);
  const std::vector<std::string> expected = {"R", "G", "B", "A", "depth", "depth_median", "n_contrib",
                                             "extra_0", "extra_1"};
  ASSERT_EQ(names, expected);
  for (const ExrChannel& c : channels) ASSERT_EQ(c.values.size(), 6u) << c.name;
  EXPECT_FLOAT_EQ(channels[0].values[4], 0.4f);  // R of pixel 4
  EXPECT_FLOAT_EQ(channels[2].values[4], 0.3f);
  EXPECT_FLOAT_EQ(channels[5].values[1], 3.0f);
  EXPECT_FLOAT_EQ(channels[6].values[5], 15.0f);
  EXPECT_FLOAT_EQ(channels[8].values[3], 103.0f);  // extra_1 of pixel 3
}

TEST(RenderOutputTest, ImageIsTheColour) {
  const RenderResult r = TinyResult(0);
  const Image image = RenderResultToImage(r);
  EXPECT_EQ(image.width, 3);
  EXPECT_EQ(image.height, 2);
  EXPECT_EQ(image.channels, 3);
  EXPECT_FLOAT_EQ(image.at(2, 0, 0), 0.2f);
  EXPECT_EQ(RenderResultToExrChannels(r).size(), 7u);
}

TEST(RenderOutputTest, BackgroundParsing) {
  const std::array<float, 3> rgb = ParseBackground("0.5,1,0");
  EXPECT_FLOAT_EQ(rgb[0], 0.5f);
  EXPECT_FLOAT_EQ(rgb[1], 1.0f);
  EXPECT_FLOAT_EQ(rgb[2], 0.0f);
  for (const char* bad : {"", "1,2", "0.1,0.2,0.3,0.4", "a,b,c", "0.1,,0.2", "2,0,0", "-0.1,0,0", "nan,0,0"})
    EXPECT_THROW(ParseBackground(bad), std::invalid_argument) << bad;
}

TEST(RenderOutputTest, CommandOptionsValidateAndConvert) {
  RenderCommandOptions options;
  options.map_path = "m.ply";
  options.camera_path = "c.json";
  options.output_path = "o.exr";
  options.background = "1,0.5,0";
  options.sh_degree = 0;
  options.near_plane = 0.2;
  options.num_threads = 2;
  EXPECT_EQ(options.Validate(), "");
  const RenderOptions render = ToRenderOptions(options);
  EXPECT_EQ(render.sh_degree, 0);
  EXPECT_DOUBLE_EQ(render.near_plane, 0.2);
  EXPECT_EQ(render.num_threads, 2);
  EXPECT_FLOAT_EQ(render.background[1], 0.5f);

  RenderCommandOptions bad = options;
  bad.output_path = "o.tiff";
  EXPECT_NE(bad.Validate().find("o.tiff"), std::string::npos);
  bad = options;
  bad.near_plane = 0;
  EXPECT_NE(bad.Validate().find("--near"), std::string::npos);
  bad = options;
  bad.sh_degree = 4;
  EXPECT_NE(bad.Validate().find("--sh-degree"), std::string::npos);
  bad = options;
  bad.map_path.clear();
  EXPECT_NE(bad.Validate().find("--map"), std::string::npos);
  EXPECT_THROW(RunRenderCommand(bad), std::invalid_argument);
}

}  // namespace
}  // namespace ugs
