#include "ugs/formats/splat_io.h"

#include <gtest/gtest.h>

#include <random>
#include <set>
#include <string>

#include "formats/splats/splat_test_util.h"

namespace ugs {
namespace {

using test::FailsWith;

class SplatIoTest : public ::testing::Test {
 protected:
  std::string Write(const std::string& name, const std::string& bytes) {
    const std::string path = dir_.Path(name);
    test::WriteFile(path, bytes);
    return path;
  }

  std::string CompressedFixture() {
    test::PlyElementSpec chunk{"chunk", {}, {std::vector<double>(12, 0.0)}};
    for (const char* name :
         {"min_x", "min_y", "min_z", "max_x", "max_y", "max_z", "min_scale_x", "min_scale_y",
          "min_scale_z", "max_scale_x", "max_scale_y", "max_scale_z"}) {
      chunk.columns.push_back({"float", name});
    }
    const test::PlyElementSpec vertex{"vertex",
                                      {{"uint", "packed_position"},
                                       {"uint", "packed_rotation"},
                                       {"uint", "packed_scale"},
                                       {"uint", "packed_color"}},
                                      {{0, 0, 0, 0x808080ff}}};
    return Write("scene.compressed.ply",
                 test::BuildPly({chunk, vertex}, test::PlyEncoding::kLittleEndian));
  }

  test::TempDir dir_;
};

TEST_F(SplatIoTest, NamesEveryFormat) {
  std::set<std::string> names;
  for (SplatFormat format :
       {SplatFormat::kInriaPly, SplatFormat::kCompressedPly, SplatFormat::kSpz}) {
    names.insert(SplatFormatName(format));
  }
  EXPECT_EQ(names.size(), 3u);
  EXPECT_EQ(std::string(SplatFormatName(SplatFormat::kSpz)), "spz");
  EXPECT_EQ(std::string(SplatFormatName(SplatFormat::kInriaPly)), "3dgs-ply");
  EXPECT_EQ(std::string(SplatFormatName(SplatFormat::kCompressedPly)), "compressed-ply");
}

TEST_F(SplatIoTest, DetectsFormatsFromContentNotExtension) {
  const std::string inria = dir_.Path("scene.spz");  // misleading extension on purpose
  WriteInriaPly(inria, test::RandomCloud(3, 1, 1));
  EXPECT_EQ(DetectSplatFormat(inria), SplatFormat::kInriaPly);

  const GaussianCloud cloud = test::RandomCloud(2, 0, 2);
  const std::string ascii =
      Write("ascii.ply",
            test::BuildPly({test::InriaVertexElement(cloud, test::InriaPropertyNames(0, false))},
                           test::PlyEncoding::kAscii));
  EXPECT_EQ(DetectSplatFormat(ascii), SplatFormat::kInriaPly);

  EXPECT_EQ(DetectSplatFormat(CompressedFixture()), SplatFormat::kCompressedPly);
  EXPECT_EQ(DetectSplatFormat(Write("legacy.ply", test::GzipStored("NGSP"))), SplatFormat::kSpz);
  EXPECT_EQ(DetectSplatFormat(Write("v4.bin", std::string("NGSP\x04\0\0\0", 8))),
            SplatFormat::kSpz);
}

TEST_F(SplatIoTest, RejectsUnknownFormats) {
  const std::string zip = Write("scene.ply", "PK\x03\x04rest");
  EXPECT_TRUE(FailsWith([&] { DetectSplatFormat(zip); }, zip,
                        {"magic", "50 4b 03 04", "expected \"ply\""}));
  const std::string empty = Write("empty.ply", "");
  EXPECT_TRUE(FailsWith([&] { DetectSplatFormat(empty); }, empty, {"magic", "(empty file)"}));
  const std::string mesh = Write(
      "mesh.ply", test::BuildPly({{"face", {{"int", "a"}}, {{1.0}}}}, test::PlyEncoding::kAscii));
  EXPECT_TRUE(
      FailsWith([&] { DetectSplatFormat(mesh); }, mesh, {"element vertex", "not a splat file"}));
  const std::string absent = dir_.Path("absent.ply");
  EXPECT_TRUE(FailsWith([&] { ReadSplatFile(absent); }, absent, {"cannot open"}));
  const std::string directory = dir_.Path("");
  EXPECT_TRUE(FailsWith([&] { ReadSplatFile(directory); }, directory, {"not a regular file"}));
}

TEST_F(SplatIoTest, ReadSplatFileDispatchesAndReportsTheFormat) {
  const GaussianCloud cloud = test::RandomCloud(4, 2, 3);
  const std::string inria = dir_.Path("scene.ply");
  WriteInriaPly(inria, cloud);
  SplatFormat format = SplatFormat::kSpz;
  const GaussianCloud read = ReadSplatFile(inria, &format);
  EXPECT_EQ(format, SplatFormat::kInriaPly);
  EXPECT_EQ(read.means, cloud.means);
  EXPECT_EQ(read.sh, cloud.sh);

  const GaussianCloud compressed = ReadSplatFile(CompressedFixture(), &format);
  EXPECT_EQ(format, SplatFormat::kCompressedPly);
  EXPECT_EQ(compressed.size(), 1u);
  EXPECT_EQ(ReadSplatFile(inria).size(), 4u);  // format_out is optional
}

// The header fields shared by both .spz layouts, then the flags byte.
std::string SpzHeader(std::uint32_t version, std::uint32_t points, int sh_degree) {
  std::string header = "NGSP";
  for (std::uint32_t value : {version, points}) {
    for (int b = 0; b < 4; ++b) header.push_back(static_cast<char>(value >> (8 * b)));
  }
  header += {static_cast<char>(sh_degree), 12, 0};
  return header;
}

std::string RandomBytes(std::size_t n, std::mt19937& rng) {
  std::string bytes(n, '\0');
  for (char& b : bytes) b = static_cast<char>(rng());
  return bytes;
}

// Truncated, overwritten and bit-flipped copies of a valid file of each
// format must load or throw FormatError: never crash, never another error.
TEST_F(SplatIoTest, MutatedFilesLoadOrThrowFormatError) {
  std::mt19937 rng(99);
  std::vector<std::string> originals;
  const std::string inria = dir_.Path("inria.ply");
  WriteInriaPly(inria, test::RandomCloud(20, 1, 4));
  originals.push_back(test::ReadFile(inria));
  originals.push_back(test::ReadFile(CompressedFixture()));
  const std::size_t points = 3;
  const std::size_t payload = points * (9 + 1 + 3 + 3 + 4 + 9);  // version 3, SH degree 1
  originals.push_back(test::GzipStored(SpzHeader(3, points, 1) + '\0' + RandomBytes(payload, rng)));
  {
    std::string v4 =
        SpzHeader(4, points, 0) + '\x05' + std::string("\x20\0\0\0", 4) + std::string(12, '\0');
    std::string frames;
    for (std::size_t size : {9 * points, points, 3 * points, 3 * points, 4 * points}) {
      const std::string frame = test::ZstdRawFrame(RandomBytes(size, rng));
      for (std::uint64_t value : {std::uint64_t{frame.size()}, std::uint64_t{size}}) {
        for (int b = 0; b < 8; ++b) v4.push_back(static_cast<char>(value >> (8 * b)));
      }
      frames += frame;
    }
    originals.push_back(v4 + frames);
  }
  for (const std::string& original : originals) {
    ASSERT_NO_THROW(ReadSplatFile(Write("original.bin", original)));
    for (int trial = 0; trial < 300; ++trial) {
      std::string mutated = original;
      const std::size_t at = rng() % mutated.size();
      switch (trial % 3) {
        case 0:
          mutated.resize(at);
          break;
        case 1:
          mutated[at] = static_cast<char>(rng());
          break;
        default:
          mutated[at] ^= static_cast<char>(1 << (rng() % 8));
          break;
      }
      const std::string path = Write("mutated.bin", mutated);
      try {
        ReadSplatFile(path);
      } catch (const FormatError&) {
      } catch (const std::exception& error) {
        ADD_FAILURE() << "trial " << trial << " threw a non-FormatError: " << error.what();
      }
    }
  }
}

}  // namespace
}  // namespace ugs
