// Version 2 of the map file: Scaffold-GS models (anchors, offsets, features,
// scalings, MLPs, the config, the embedding) round trip exactly, maps without
// uncertainty round trip as such, and version 1 files written before
// version 2 existed still read.
#include <gtest/gtest.h>

#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "common/numeric_csv.h"
#include "formats/map/map_test_util.h"
#include "ugs/formats/map_file.h"

namespace ugs {
namespace {

using test::Cloud;

ScaffoldGsConfig FullConfig() {
  ScaffoldGsConfig c;
  c.feat_dim = 16;
  c.n_offsets = 5;
  c.voxel_size = 0.01;
  c.appearance_dim = 4;
  c.use_feat_bank = true;
  c.add_opacity_dist = c.add_cov_dist = c.add_color_dist = true;
  return c;
}

TEST(MapScaffoldTest, EveryArrayMlpAndConfigRoundTripsExactly) {
  test::MapTempDir dir;
  for (const ScaffoldGsConfig& config : {ScaffoldGsConfig{}, FullConfig()}) {
    const std::string path = dir.Path("scaffold.vdb");
    UncertaintyMap map = test::RandomScaffoldMap(500, config, 21);
    map.provenance = test::FullProvenance();
    map.provenance.kept_fraction = 0.4375;
    WriteMapFile(path, map);
    const UncertaintyMap read = ReadMapFile(path);
    ASSERT_EQ(KindOf(read.model), SplatModelKind::kScaffoldGs);
    EXPECT_TRUE(std::get<ScaffoldGsModel>(read.model) == std::get<ScaffoldGsModel>(map.model));
    EXPECT_EQ(read.uncertainty, map.uncertainty);
    EXPECT_EQ(read.information, map.information);
    EXPECT_EQ(read.provenance, map.provenance);
    EXPECT_GT(read.voxel_size, 0.0);
  }
}

TEST(MapScaffoldTest, FieldIsSplattedFromTheNeuralGaussianCentres) {
  UncertaintyMap map = test::RandomScaffoldMap(50, ScaffoldGsConfig{}, 4);
  const ScaffoldGsModel& m = std::get<ScaffoldGsModel>(map.model);
  // Every neural Gaussian of anchor 7 is very uncertain, the rest certain:
  // the field at those centres (not at the anchor) must be high.
  for (float& u : map.uncertainty) u = 0.01f;
  const int k = m.config.n_offsets;
  for (int j = 0; j < k; ++j) map.uncertainty[7 * k + j] = 10.0f;
  map.voxel_size = 0.02;  // fine: centres rarely share voxels
  const UncertaintyField field = UncertaintyField::Build(map);
  for (int j = 0; j < k; ++j) {
    Eigen::Vector3d centre;
    for (int c = 0; c < 3; ++c)
      centre[c] = m.anchors[3 * 7 + c] + m.offsets[3 * (7 * k + j) + c] * std::exp(m.scalings[6 * 7 + c]);
    EXPECT_GT(field.At(centre), 1.0f) << "offset " << j;
  }
}

TEST(MapScaffoldTest, MapsWithoutUncertaintyRoundTripWithoutIt) {
  test::MapTempDir dir;
  const std::string path = dir.Path("plain.vdb");
  UncertaintyMap explicit_map = test::RandomMap(200, 2, 8, false);
  explicit_map.uncertainty.clear();
  WriteMapFile(path, explicit_map);
  UncertaintyField field;
  const UncertaintyMap read = ReadMapFile(path, &field);
  EXPECT_TRUE(read.uncertainty.empty());
  EXPECT_TRUE(read.information.empty());
  EXPECT_EQ(Cloud(read).means, Cloud(explicit_map).means);
  EXPECT_EQ(field.active_voxels(), 0u);
  EXPECT_EQ(field.background(), 0.0f);

  const UncertaintyMap scaffold = test::RandomScaffoldMap(30, ScaffoldGsConfig{}, 2, false);
  WriteMapFile(path, scaffold);
  const UncertaintyMap read_scaffold = ReadMapFile(path);
  EXPECT_TRUE(read_scaffold.uncertainty.empty());
  EXPECT_TRUE(std::get<ScaffoldGsModel>(read_scaffold.model) == std::get<ScaffoldGsModel>(scaffold.model));
}

TEST(MapScaffoldTest, BadScaffoldMapsAreRejectedOnWrite) {
  test::MapTempDir dir;
  const std::string path = dir.Path("bad.vdb");
  UncertaintyMap map = test::RandomScaffoldMap(20, ScaffoldGsConfig{}, 3);
  map.uncertainty.pop_back();
  EXPECT_TRUE(test::FailsWith([&] { WriteMapFile(path, map); }, path, {"uncertainty", "199", "200 neural Gaussians"}));
  map = test::RandomScaffoldMap(20, ScaffoldGsConfig{}, 3);
  std::get<ScaffoldGsModel>(map.model).cov_mlp.output.bias[5] = std::nanf("");
  EXPECT_TRUE(test::FailsWith([&] { WriteMapFile(path, map); }, path, {"scaffold-gs model", "cov_mlp.2.bias[5]"}));
  map = test::RandomScaffoldMap(20, ScaffoldGsConfig{}, 3);
  std::get<ScaffoldGsModel>(map.model).features.pop_back();
  EXPECT_TRUE(test::FailsWith([&] { WriteMapFile(path, map); }, path, {"features", "639", "640"}));
  EXPECT_FALSE(std::filesystem::exists(path));
}

TEST(MapScaffoldTest, VersionOneFilesStillRead) {
  const std::string fixture = std::string(UGS_SOURCE_DIR) + "/tests/fixtures/map_v1/random12_sh1";
  const UncertaintyMap map = ReadMapFile(fixture + ".vdb");
  // The values, written from the map in memory by the program that wrote
  // the version 1 file, before version 2 existed.
  const std::vector<std::vector<double>> rows = test::ReadNumericCsv(fixture + ".csv");
  ASSERT_EQ(rows.size(), 12u);
  const GaussianCloud& cloud = Cloud(map);
  ASSERT_EQ(cloud.size(), 12u);
  EXPECT_EQ(cloud.sh_degree, 1);
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const std::vector<double>& r = rows[i];
    ASSERT_EQ(r.size(), 26u);
    for (int c = 0; c < 3; ++c) EXPECT_EQ(cloud.means[3 * i + c], float(r[1 + c]));
    for (int c = 0; c < 3; ++c) EXPECT_EQ(cloud.log_scales[3 * i + c], float(r[4 + c]));
    for (int c = 0; c < 4; ++c) EXPECT_EQ(cloud.rotations[4 * i + c], float(r[7 + c]));
    EXPECT_EQ(cloud.opacity_logits[i], float(r[11]));
    for (int c = 0; c < 12; ++c) EXPECT_EQ(cloud.sh[12 * i + c], float(r[12 + c]));
    EXPECT_EQ(map.uncertainty[i], float(r[24]));
    EXPECT_EQ(map.information[i], float(r[25]));
  }
  EXPECT_EQ(map.provenance.source, test::FullProvenance().source);
  EXPECT_EQ(map.provenance.kept_fraction, -1.0);
}

}  // namespace
}  // namespace ugs
