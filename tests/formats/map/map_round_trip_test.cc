// Exact round trips through the map file: every parameter and attribute, the
// original order, the provenance, for SH degrees 0..3 and every compression.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <limits>
#include <string>

#include "formats/map/map_test_util.h"
#include "ugs/formats/map_file.h"

namespace ugs {
namespace {

using test::Cloud;

void ExpectSameParameters(const UncertaintyMap& expected, const UncertaintyMap& actual) {
  EXPECT_EQ(Cloud(actual).sh_degree, Cloud(expected).sh_degree);
  EXPECT_EQ(Cloud(actual).means, Cloud(expected).means);
  EXPECT_EQ(Cloud(actual).log_scales, Cloud(expected).log_scales);
  EXPECT_EQ(Cloud(actual).rotations, Cloud(expected).rotations);
  EXPECT_EQ(Cloud(actual).opacity_logits, Cloud(expected).opacity_logits);
  EXPECT_EQ(Cloud(actual).sh, Cloud(expected).sh);
  EXPECT_EQ(actual.uncertainty, expected.uncertainty);
  EXPECT_EQ(actual.information, expected.information);
}

class MapRoundTripTest : public ::testing::TestWithParam<int> {};

TEST_P(MapRoundTripTest, RestoresEveryParameterInTheOriginalOrder) {
  const int sh_degree = GetParam();
  test::MapTempDir dir;
  const std::string path = dir.Path("map.vdb");
  UncertaintyMap map = test::RandomMap(700, sh_degree, 11 + sh_degree);
  map.provenance = test::FullProvenance();
  WriteMapFile(path, map);
  const UncertaintyMap read = ReadMapFile(path);
  ExpectSameParameters(map, read);
  EXPECT_EQ(read.provenance, map.provenance);
  EXPECT_GT(read.voxel_size, 0.0);
}

INSTANTIATE_TEST_SUITE_P(ShDegrees, MapRoundTripTest, ::testing::Values(0, 1, 2, 3));

TEST(MapFileTest, EveryCompressionRoundTripsExactly) {
  test::MapTempDir dir;
  const UncertaintyMap map = test::RandomMap(300, 1, 5);
  for (MapCompression compression : {MapCompression::kNone, MapCompression::kBlosc, MapCompression::kZip}) {
    const std::string path = dir.Path("map-" + std::to_string(static_cast<int>(compression)) + ".vdb");
    WriteMapFile(path, map, {compression});
    ExpectSameParameters(map, ReadMapFile(path));
  }
}

TEST(MapFileTest, MeansSurviveExactlyAtExtremeMagnitudes) {
  // Voxel offsets are stored in float: exact only because the point grid's
  // voxel size is a power of two (<= 1); subnormals and large values probe it.
  test::MapTempDir dir;
  const std::string path = dir.Path("map.vdb");
  UncertaintyMap map = test::RandomMap(64, 0, 3);
  const float extremes[] = {1e-40f, -3e-39f, 1.17549435e-38f, 12345.678f, -98765.4f, 0.1f, 1e-7f, 0.0f};
  for (std::size_t i = 0; i < Cloud(map).means.size(); ++i) {
    Cloud(map).means[i] = extremes[i % std::size(extremes)] * (i % 3 == 0 ? 1.0f : 1.0001f);
  }
  WriteMapFile(path, map);
  EXPECT_EQ(Cloud(ReadMapFile(path)).means, Cloud(map).means);
}

TEST(MapFileTest, InformationIsOptional) {
  test::MapTempDir dir;
  const std::string path = dir.Path("map.vdb");
  const UncertaintyMap map = test::RandomMap(200, 0, 7, /*with_information=*/false);
  WriteMapFile(path, map);
  const UncertaintyMap read = ReadMapFile(path);
  EXPECT_TRUE(read.information.empty());
  ExpectSameParameters(map, read);
}

TEST(MapFileTest, EmptyMapRoundTrips) {
  test::MapTempDir dir;
  const std::string path = dir.Path("map.vdb");
  UncertaintyMap map;
  Cloud(map).sh_degree = 2;
  map.provenance = test::FullProvenance();
  WriteMapFile(path, map);
  UncertaintyField field;
  const UncertaintyMap read = ReadMapFile(path, &field);
  EXPECT_EQ(Cloud(read).size(), 0u);
  EXPECT_EQ(Cloud(read).sh_degree, 2);
  EXPECT_EQ(read.provenance, map.provenance);
  EXPECT_EQ(field.active_voxels(), 0u);
  EXPECT_EQ(field.At(Eigen::Vector3d(1, 2, 3)), 0.0f);
}

TEST(MapFileTest, CoincidentAndSingleGaussiansGetAUsableVoxelSize) {
  test::MapTempDir dir;
  const std::string path = dir.Path("map.vdb");
  UncertaintyMap map = test::RandomMap(50, 0, 9);
  for (std::size_t i = 0; i < Cloud(map).means.size(); ++i) Cloud(map).means[i] = (i % 3) + 0.5f;
  WriteMapFile(path, map);
  const UncertaintyMap read = ReadMapFile(path);
  EXPECT_GT(read.voxel_size, 0.0);
  EXPECT_TRUE(std::isfinite(read.voxel_size));
  ExpectSameParameters(map, read);
  const UncertaintyMap one = test::RandomMap(1, 3, 2);
  WriteMapFile(path, one);
  ExpectSameParameters(one, ReadMapFile(path));
}

TEST(MapFileTest, GivenVoxelSizeIsKept) {
  test::MapTempDir dir;
  const std::string path = dir.Path("map.vdb");
  UncertaintyMap map = test::RandomMap(100, 0, 4);
  map.voxel_size = 0.37;
  WriteMapFile(path, map);
  EXPECT_DOUBLE_EQ(ReadMapFile(path).voxel_size, 0.37);
}

TEST(MapFileTest, RewritingAReadMapGivesTheSameField) {
  test::MapTempDir dir;
  const std::string first = dir.Path("first.vdb");
  const std::string second = dir.Path("second.vdb");
  WriteMapFile(first, test::RandomMap(400, 0, 21));
  WriteMapFile(second, ReadMapFile(first));
  const UncertaintyField a = UncertaintyField::Load(first);
  const UncertaintyField b = UncertaintyField::Load(second);
  EXPECT_EQ(a.voxel_size(), b.voxel_size());
  EXPECT_EQ(a.active_voxels(), b.active_voxels());
  for (double x = -5; x <= 5; x += 0.37) {
    EXPECT_EQ(a.At(Eigen::Vector3d(x, 0.3 * x, -0.5 * x)), b.At(Eigen::Vector3d(x, 0.3 * x, -0.5 * x)));
  }
}

TEST(MapFileTest, FailedWriteLeavesNoFile) {
  test::MapTempDir dir;
  const std::string path = dir.Path("no-such-folder/map.vdb");
  EXPECT_THROW(WriteMapFile(path, test::RandomMap(10, 0, 1)), FormatError);
  EXPECT_FALSE(std::filesystem::exists(path));
  EXPECT_FALSE(std::filesystem::exists(path + ".partial"));
}

TEST(MapFileTest, IsMapFileSniffsTheOpenVdbMagic) {
  test::MapTempDir dir;
  const std::string map_path = dir.Path("map.vdb");
  const std::string ply_path = dir.Path("map.ply");
  WriteMapFile(map_path, test::RandomMap(10, 0, 1));
  test::WriteBytes(ply_path, "ply\nformat binary_little_endian 1.0\nend_header\n");
  EXPECT_TRUE(IsMapFile(map_path));
  EXPECT_FALSE(IsMapFile(ply_path));
  EXPECT_FALSE(IsMapFile(dir.Path("missing.vdb")));
}

}  // namespace
}  // namespace ugs

namespace ugs {
namespace {

// The retrieval index: every value back exactly (poses and intrinsics are
// doubles, the vocabulary floats) but the descriptors (half floats), names
// in order; a map without one reads back without one.
TEST(MapRetrievalTest, TheIndexReadsBackExactly) {
  test::MapTempDir dir;
  UncertaintyMap map = test::RandomMap(50, 0, 5);
  map.retrieval = test::RandomRetrievalIndex(7, 9);
  ASSERT_EQ(map.retrieval.Validate(), "");
  WriteMapFile(dir.Path("with.vdb"), map);
  const RetrievalIndex read = ReadMapFile(dir.Path("with.vdb")).retrieval;
  const RetrievalIndex& want = map.retrieval;
  EXPECT_EQ(read.recipe, want.recipe);
  EXPECT_EQ(read.source, want.source);
  EXPECT_EQ(read.working_width, want.working_width);
  EXPECT_EQ(read.num_words, want.num_words);
  EXPECT_EQ(read.feature_dim, want.feature_dim);
  EXPECT_EQ(read.vocabulary, want.vocabulary);
  // Descriptors are stored as half floats and made unit again on reading.
  ASSERT_EQ(read.descriptors.size(), want.descriptors.size());
  for (std::size_t i = 0; i < want.descriptors.size(); ++i) {
    EXPECT_NEAR(read.descriptors[i], want.descriptors[i], 1e-3) << i;
  }
  ASSERT_EQ(read.views.size(), want.views.size());
  for (std::size_t v = 0; v < want.views.size(); ++v) {
    EXPECT_EQ(read.views[v].name, want.views[v].name);
    EXPECT_EQ(read.views[v].camera.width, want.views[v].camera.width);
    EXPECT_EQ(read.views[v].camera.height, want.views[v].camera.height);
    EXPECT_EQ(read.views[v].camera.fx, want.views[v].camera.fx);
    EXPECT_EQ(read.views[v].camera.cy, want.views[v].camera.cy);
    EXPECT_EQ(read.views[v].cam_from_world.translation, want.views[v].cam_from_world.translation);
    EXPECT_EQ(read.views[v].cam_from_world.rotation.coeffs(), want.views[v].cam_from_world.rotation.coeffs());
  }
  map.retrieval = {};
  WriteMapFile(dir.Path("without.vdb"), map);
  EXPECT_TRUE(ReadMapFile(dir.Path("without.vdb")).retrieval.empty());
}

TEST(MapRetrievalTest, AnInconsistentIndexIsRefusedOnWrite) {
  test::MapTempDir dir;
  UncertaintyMap map = test::RandomMap(20, 0, 5);
  map.retrieval = test::RandomRetrievalIndex(3, 9);
  map.retrieval.descriptors.pop_back();
  const std::string path = dir.Path("bad.vdb");
  EXPECT_TRUE(test::FailsWith([&] { WriteMapFile(path, map); }, path, {"retrieval", "descriptors hold 35 values"}));
  EXPECT_FALSE(std::filesystem::exists(path));
}

}  // namespace
}  // namespace ugs
