#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <string>

#include "formats/splats/splat_test_util.h"
#include "ugs/formats/splat_io.h"

namespace ugs {
namespace {

using test::BuildPly;
using test::FailsWith;
using test::InriaPropertyNames;
using test::InriaVertexElement;
using test::PlyEncoding;
using test::ReplaceOnce;

void ExpectSameCloud(const GaussianCloud& actual, const GaussianCloud& expected,
                     const std::string& context) {
  ASSERT_EQ(actual.sh_degree, expected.sh_degree) << context;
  ASSERT_EQ(actual.size(), expected.size()) << context;
  EXPECT_EQ(actual.means, expected.means) << context;
  EXPECT_EQ(actual.log_scales, expected.log_scales) << context;
  EXPECT_EQ(actual.rotations, expected.rotations) << context;
  EXPECT_EQ(actual.opacity_logits, expected.opacity_logits) << context;
  EXPECT_EQ(actual.sh, expected.sh) << context;
}

class InriaPlyTest : public ::testing::Test {
 protected:
  std::string Write(const std::string& name, const std::string& bytes) {
    const std::string path = dir_.Path(name);
    test::WriteFile(path, bytes);
    return path;
  }

  test::TempDir dir_;
};

TEST_F(InriaPlyTest, RoundTripsEveryShDegree) {
  for (int degree = 0; degree <= 3; ++degree) {
    const GaussianCloud cloud = test::RandomCloud(37, degree, 10 + degree);
    const std::string path = dir_.Path("roundtrip_" + std::to_string(degree) + ".ply");
    WriteInriaPly(path, cloud);
    ExpectSameCloud(ReadInriaPly(path), cloud, "degree " + std::to_string(degree));
  }
}

TEST_F(InriaPlyTest, WritesTheInriaLayoutWithZeroNormals) {
  const GaussianCloud cloud = test::RandomCloud(5, 2, 3);
  const std::string path = dir_.Path("layout.ply");
  WriteInriaPly(path, cloud);
  // The same cloud written by the independent fixture writer, minus its comment line.
  std::string expected = BuildPly({InriaVertexElement(cloud, InriaPropertyNames(2, true))},
                                  PlyEncoding::kLittleEndian);
  expected = ReplaceOnce(expected, "comment written by the splat tests\n", "");
  EXPECT_EQ(test::ReadFile(path), expected);
}

TEST_F(InriaPlyTest, WritesAnEmptyCloud) {
  const std::string path = dir_.Path("empty.ply");
  WriteInriaPly(path, GaussianCloud());
  EXPECT_EQ(ReadInriaPly(path).size(), 0u);
}

TEST_F(InriaPlyTest, ReadsLittleBigEndianAndAsciiWithAndWithoutNormals) {
  const PlyEncoding encodings[] = {PlyEncoding::kLittleEndian, PlyEncoding::kBigEndian,
                                   PlyEncoding::kAscii};
  const char* encoding_names[] = {"le", "be", "ascii"};
  for (int degree = 0; degree <= 3; ++degree) {
    const GaussianCloud cloud = test::RandomCloud(11, degree, 20 + degree);
    for (bool normals : {true, false}) {  // no normals: the gsplat variant
      for (int e = 0; e < 3; ++e) {
        const std::string context = std::string(encoding_names[e]) + " degree " +
                                    std::to_string(degree) + (normals ? " normals" : " no normals");
        const std::string path =
            Write(context + ".ply",
                  BuildPly({InriaVertexElement(cloud, InriaPropertyNames(degree, normals))},
                           encodings[e]));
        ExpectSameCloud(ReadInriaPly(path), cloud, context);
      }
    }
  }
}

TEST_F(InriaPlyTest, ReadsAnyPropertyOrderAndIgnoresUnknownProperties) {
  const GaussianCloud cloud = test::RandomCloud(9, 3, 4);
  std::vector<std::string> names = InriaPropertyNames(3, true);
  names.insert(names.end(), {"segment_id", "confidence", "extra_0"});
  std::shuffle(names.begin(), names.end(), std::mt19937(5));
  test::PlyElementSpec vertex = InriaVertexElement(cloud, names);
  for (test::PlyColumn& column : vertex.columns) {
    if (column.name == "segment_id") column.type = "uchar";
  }
  for (auto encoding : {PlyEncoding::kLittleEndian, PlyEncoding::kBigEndian, PlyEncoding::kAscii}) {
    const std::string path = Write("shuffled.ply", BuildPly({vertex}, encoding));
    ExpectSameCloud(ReadInriaPly(path), cloud,
                    "shuffled, encoding " + std::to_string(static_cast<int>(encoding)));
  }
}

TEST_F(InriaPlyTest, ConvertsOtherScalarTypes) {
  GaussianCloud cloud = test::RandomCloud(6, 1, 8);
  for (float& v : cloud.opacity_logits) v = std::round(v);  // stored as short below
  test::PlyElementSpec vertex = InriaVertexElement(cloud, InriaPropertyNames(1, false), "double");
  for (test::PlyColumn& column : vertex.columns) {
    if (column.name == "opacity") column.type = "short";
    if (column.name == "y") column.type = "float32";
  }
  const std::string path = Write("types.ply", BuildPly({vertex}, PlyEncoding::kBigEndian));
  ExpectSameCloud(ReadInriaPly(path), cloud, "mixed types");
}

TEST_F(InriaPlyTest, ReportsAMissingRequiredProperty) {
  const GaussianCloud cloud = test::RandomCloud(3, 0, 1);
  for (const std::string missing : {"rot_3", "opacity", "x", "f_dc_1", "scale_2"}) {
    std::vector<std::string> names = InriaPropertyNames(0, true);
    names.erase(std::find(names.begin(), names.end(), missing));
    const std::string path = Write(
        "missing.ply", BuildPly({InriaVertexElement(cloud, names)}, PlyEncoding::kLittleEndian));
    EXPECT_TRUE(FailsWith([&] { ReadInriaPly(path); }, path,
                          {"element vertex property " + missing, "missing"}));
  }
}

TEST_F(InriaPlyTest, RejectsFRestCountsThatAreNoShDegree) {
  const GaussianCloud cloud = test::RandomCloud(3, 1, 1);
  std::vector<std::string> names = InriaPropertyNames(1, true);
  names.push_back("f_rest_9");
  const std::string ten =
      Write("ten.ply", BuildPly({InriaVertexElement(cloud, names)}, PlyEncoding::kLittleEndian));
  EXPECT_TRUE(FailsWith([&] { ReadInriaPly(ten); }, ten,
                        {"f_rest_*", "10 f_rest_* properties", "0, 9, 24 or 45"}));

  names = InriaPropertyNames(1, true);
  std::replace(names.begin(), names.end(), std::string("f_rest_8"), std::string("f_rest_12"));
  const std::string gap =
      Write("gap.ply", BuildPly({InriaVertexElement(cloud, names)}, PlyEncoding::kLittleEndian));
  EXPECT_TRUE(
      FailsWith([&] { ReadInriaPly(gap); }, gap, {"element vertex property f_rest_8", "missing"}));
}

TEST_F(InriaPlyTest, ReportsNonFiniteValuesWithIndexAndProperty) {
  for (const float bad :
       {std::numeric_limits<float>::quiet_NaN(), std::numeric_limits<float>::infinity()}) {
    GaussianCloud cloud = test::RandomCloud(4, 0, 2);
    cloud.log_scales[3 * 2 + 1] = bad;
    for (auto encoding : {PlyEncoding::kLittleEndian, PlyEncoding::kAscii}) {
      const std::string path = Write(
          "nan.ply", BuildPly({InriaVertexElement(cloud, InriaPropertyNames(0, true))}, encoding));
      EXPECT_TRUE(FailsWith([&] { ReadInriaPly(path); }, path,
                            {"element vertex property scale_1", "at vertex 2", "not finite"}));
    }
  }
}

TEST_F(InriaPlyTest, ReportsAHeaderWhoseByteOrderDoesNotMatchTheData) {
  const GaussianCloud cloud = test::RandomCloud(50, 1, 6);
  const std::string path = dir_.Path("wrong_order.ply");
  WriteInriaPly(path, cloud);
  // Padded to the same length, so the header still ends where the data starts.
  const std::string lying =
      Write("lying.ply",
            ReplaceOnce(test::ReadFile(path), "binary_little_endian", "binary_big_endian   "));
  EXPECT_TRUE(FailsWith([&] { ReadInriaPly(lying); }, lying,
                        {"element vertex property", "byte order", "binary_big_endian"}));
}

TEST_F(InriaPlyTest, RejectsTruncatedFilesAndCountsBeyondTheData) {
  const GaussianCloud cloud = test::RandomCloud(5, 0, 7);
  const std::string path = dir_.Path("good.ply");
  WriteInriaPly(path, cloud);
  const std::string good = test::ReadFile(path);

  const std::string truncated = Write("truncated.ply", good.substr(0, good.size() - 10));
  EXPECT_TRUE(FailsWith([&] { ReadInriaPly(truncated); }, truncated,
                        {"element vertex", "header declares 5 records of 68 bytes", "truncated"}));
  // A huge count must fail on the size check, not on an allocation.
  const std::string huge =
      Write("huge.ply", ReplaceOnce(good, "element vertex 5", "element vertex 2000000000"));
  EXPECT_TRUE(
      FailsWith([&] { ReadInriaPly(huge); }, huge, {"element vertex", "2000000000 records"}));
  const std::string absurd =
      Write("absurd.ply", ReplaceOnce(good, "element vertex 5", "element vertex 99999999999"));
  EXPECT_TRUE(FailsWith([&] { ReadInriaPly(absurd); }, absurd, {"99999999999 is absurd"}));
  const std::string fewer =
      Write("fewer.ply", ReplaceOnce(good, "element vertex 5", "element vertex 4"));
  EXPECT_TRUE(FailsWith([&] { ReadInriaPly(fewer); }, fewer, {"68 bytes follow the last element"}));
}

TEST_F(InriaPlyTest, PointsACompressedPlyToItsReader) {
  const test::PlyElementSpec chunk{"chunk", {{"float", "min_x"}}, {{0.0}}};
  const test::PlyElementSpec vertex{"vertex", {{"uint", "packed_position"}}, {{1.0}}};
  const std::string path =
      Write("compressed.ply", BuildPly({chunk, vertex}, PlyEncoding::kLittleEndian));
  EXPECT_TRUE(FailsWith([&] { ReadInriaPly(path); }, path,
                        {"element vertex property x", "ReadCompressedPly"}));
}

TEST_F(InriaPlyTest, RejectsFilesWithoutVertices) {
  const std::string path =
      Write("no_vertex.ply", BuildPly({{"face", {{"int", "a"}}, {{1.0}}}}, PlyEncoding::kAscii));
  EXPECT_TRUE(FailsWith([&] { ReadInriaPly(path); }, path, {"element vertex", "missing"}));
  const std::string absent = dir_.Path("absent.ply");
  EXPECT_TRUE(FailsWith([&] { ReadInriaPly(absent); }, absent, {"file", "cannot open"}));
}

TEST_F(InriaPlyTest, WriterRefusesInvalidCloudsAndUnwritablePaths) {
  GaussianCloud cloud = test::RandomCloud(3, 0, 9);
  cloud.rotations[5] = std::numeric_limits<float>::quiet_NaN();
  const std::string path = dir_.Path("invalid.ply");
  EXPECT_TRUE(FailsWith([&] { WriteInriaPly(path, cloud); }, path, {"cloud", "rotations[5]"}));
  const std::string unwritable = dir_.Path("no/such/dir/out.ply");
  EXPECT_TRUE(FailsWith([&] { WriteInriaPly(unwritable, test::RandomCloud(1, 0, 1)); }, unwritable,
                        {"cannot create"}));
}

}  // namespace
}  // namespace ugs
