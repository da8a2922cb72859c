// Bad input through the public API: maps rejected on write, and files that
// are missing, not OpenVDB, truncated, corrupt or padded: always a
// FormatError naming the file, never a crash.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <string>

#include "formats/map/map_test_util.h"
#include "ugs/formats/map_file.h"

namespace ugs {
namespace {

using test::Cloud;

constexpr float kNan = std::numeric_limits<float>::quiet_NaN();

// Both readers, for files every reader must reject.
::testing::AssertionResult BothReadersFail(const std::string& path, const std::vector<std::string_view>& parts) {
  ::testing::AssertionResult map = test::FailsWith([&] { ReadMapFile(path); }, path, parts);
  if (!map) return map;
  return test::FailsWith([&] { UncertaintyField::Load(path); }, path, parts);
}

TEST(MapWriteErrorsTest, NanUncertaintyIsRejectedAndNothingIsWritten) {
  test::MapTempDir dir;
  const std::string path = dir.Path("map.vdb");
  UncertaintyMap map = test::RandomMap(20, 0, 1);
  map.uncertainty[3] = kNan;
  EXPECT_TRUE(test::FailsWith([&] { WriteMapFile(path, map); }, path, {"uncertainty", "uncertainty[3]", "nan"}));
  EXPECT_FALSE(std::filesystem::exists(path));
}

TEST(MapWriteErrorsTest, NonFiniteInformationIsRejected) {
  test::MapTempDir dir;
  const std::string path = dir.Path("map.vdb");
  UncertaintyMap map = test::RandomMap(20, 0, 1);
  map.information[7] = std::numeric_limits<float>::infinity();
  EXPECT_TRUE(test::FailsWith([&] { WriteMapFile(path, map); }, path, {"information[7]", "inf"}));
}

TEST(MapWriteErrorsTest, WrongArraySizesAreRejected) {
  test::MapTempDir dir;
  const std::string path = dir.Path("map.vdb");
  UncertaintyMap map = test::RandomMap(20, 0, 1);
  map.uncertainty.pop_back();
  EXPECT_TRUE(test::FailsWith([&] { WriteMapFile(path, map); }, path, {"uncertainty", "19", "20 Gaussians"}));
  map = test::RandomMap(20, 0, 1);
  map.information.resize(5);
  EXPECT_TRUE(test::FailsWith([&] { WriteMapFile(path, map); }, path, {"information", "5 values"}));
  map = test::RandomMap(20, 1, 1);
  Cloud(map).sh.pop_back();
  EXPECT_TRUE(test::FailsWith([&] { WriteMapFile(path, map); }, path, {"gaussians", "sh"}));
}

TEST(MapWriteErrorsTest, NonFiniteParametersAndBadVoxelSizesAreRejected) {
  test::MapTempDir dir;
  const std::string path = dir.Path("map.vdb");
  UncertaintyMap map = test::RandomMap(20, 0, 1);
  Cloud(map).means[4] = kNan;
  EXPECT_TRUE(test::FailsWith([&] { WriteMapFile(path, map); }, path, {"gaussians", "means[4]"}));
  map = test::RandomMap(20, 0, 1);
  map.voxel_size = -1;
  EXPECT_TRUE(test::FailsWith([&] { WriteMapFile(path, map); }, path, {"voxel_size"}));
  map.voxel_size = 1e-12;  // 5 m / 1e-12 overflows int32 voxel indices
  EXPECT_TRUE(test::FailsWith([&] { WriteMapFile(path, map); }, path, {"voxel_size", "overflow"}));
}

TEST(MapReadErrorsTest, MissingFile) {
  test::MapTempDir dir;
  const std::string path = dir.Path("missing.vdb");
  EXPECT_TRUE(BothReadersFail(path, {"cannot open"}));
}

TEST(MapReadErrorsTest, NonVdbFiles) {
  test::MapTempDir dir;
  const std::string path = dir.Path("not-a-map.vdb");
  for (const std::string& bytes : {std::string(), std::string("ply\nformat ascii 1.0\nend_header\n"),
                                   std::string(100, '\0'), std::string("\x20\x42\x44", 3)}) {
    test::WriteBytes(path, bytes);
    EXPECT_TRUE(BothReadersFail(path, {"not an OpenVDB file"}));
    EXPECT_FALSE(IsMapFile(path));
  }
}

TEST(MapReadErrorsTest, TruncatedFilesAtManyLengths) {
  test::MapTempDir dir;
  const std::string good = dir.Path("good.vdb");
  const std::string path = dir.Path("truncated.vdb");
  WriteMapFile(good, test::RandomMap(300, 2, 4));
  const std::string bytes = test::ReadBytes(good);
  std::vector<std::size_t> lengths = {8, 9, 27, 28, 29, 100, 1000};
  for (std::size_t fraction = 1; fraction < 16; ++fraction) lengths.push_back(bytes.size() * fraction / 16);
  for (std::size_t tail = 1; tail <= 24; ++tail) lengths.push_back(bytes.size() - tail);
  for (std::size_t length : lengths) {
    test::WriteBytes(path, std::string_view(bytes).substr(0, length));
    EXPECT_TRUE(BothReadersFail(path, {"truncated"})) << "length " << length << " of " << bytes.size();
  }
}

TEST(MapReadErrorsTest, CorruptBytesAnywhereAreCaught) {
  test::MapTempDir dir;
  const std::string good = dir.Path("good.vdb");
  const std::string path = dir.Path("corrupt.vdb");
  WriteMapFile(good, test::RandomMap(300, 1, 6));
  const std::string bytes = test::ReadBytes(good);
  std::mt19937 rng(3);
  for (int trial = 0; trial < 40; ++trial) {
    std::string corrupt = bytes;
    // Past the magic (a changed magic is "not an OpenVDB file") and before the trailer.
    const std::size_t at = std::uniform_int_distribution<std::size_t>(8, bytes.size() - 21)(rng);
    corrupt[at] = static_cast<char>(corrupt[at] ^ (1 + trial % 255));
    test::WriteBytes(path, corrupt);
    EXPECT_TRUE(BothReadersFail(path, {"corrupt", "CRC-32"})) << "byte " << at;
  }
}

TEST(MapReadErrorsTest, GarbageWithTheMagicAndJunkAfterTheTrailer) {
  test::MapTempDir dir;
  const std::string good = dir.Path("good.vdb");
  const std::string path = dir.Path("bad.vdb");
  WriteMapFile(good, test::RandomMap(50, 0, 2));
  const std::string bytes = test::ReadBytes(good);
  std::mt19937 rng(5);
  std::string garbage = bytes.substr(0, 8);
  for (int i = 0; i < 5000; ++i) garbage.push_back(static_cast<char>(rng()));
  test::WriteBytes(path, garbage);
  EXPECT_TRUE(BothReadersFail(path, {"truncated, or not written by WriteMapFile"}));
  test::WriteBytes(path, bytes + "junk after the map");
  EXPECT_TRUE(BothReadersFail(path, {"no UGS integrity trailer"}));
  // A trailer whose recorded length disagrees with the file.
  std::string shifted = bytes.substr(0, bytes.size() - 20) + "pad" + bytes.substr(bytes.size() - 20);
  test::WriteBytes(path, shifted);
  EXPECT_TRUE(BothReadersFail(path, {"the trailer records"}));
}

// Crafted content under a valid trailer (the CRC proves only that the bytes
// are those written): metadata lengths are checked against the bytes left
// before OpenVDB sizes a string from them.
TEST(MapReadErrorsTest, CraftedMetadataLengthsUnderAValidTrailer) {
  test::MapTempDir dir;
  const std::string good = dir.Path("good.vdb");
  const std::string path = dir.Path("crafted.vdb");
  WriteMapFile(good, test::RandomMap(20, 0, 3));
  const std::string content = test::Unsealed(good);
  const std::string key = "ugs_format_version";
  const std::size_t at = content.find(std::string("\x12\0\0\0", 4) + key);  // its length, 18, LE
  ASSERT_NE(at, std::string::npos);
  std::string crafted = content;
  crafted.replace(at, 4, std::string("\xf0\xff\xff\xff", 4));  // a 4 GiB key
  test::WriteBytes(path, test::Sealed(crafted));
  EXPECT_TRUE(BothReadersFail(path, {"metadata", "key of 4294967280 bytes, but only"}));
  crafted = content;
  const std::size_t type = content.find("int32", at);  // the value type of ugs_format_version
  ASSERT_NE(type, std::string::npos);
  crafted.replace(type + 5, 4, std::string("\x00\x00\x00\x7f", 4));  // its value: 2 GiB
  test::WriteBytes(path, test::Sealed(crafted));
  EXPECT_TRUE(BothReadersFail(path, {"metadata", "value of 2130706432 bytes, but only"}));
}

// Found by fuzz_map_file: OpenVDB content (under a valid trailer) whose zip
// block size reads as 7.2e18 bytes; OpenVDB allocates from it before reading.
// The allocation fails and the reader names the file rather than crashing.
TEST(MapReadErrorsTest, FuzzReproducerWithAnAbsurdZipBlockSize) {
#if defined(__SANITIZE_ADDRESS__)
  // OpenVDB sizes the buffer (7e18 bytes) before reading it; a release build
  // gets std::bad_alloc, which the reader reports, but AddressSanitizer's
  // operator new aborts on a size that large instead of throwing. The
  // release suite (ctest) runs this test.
  GTEST_SKIP() << "AddressSanitizer aborts on a 7e18-byte operator new instead of throwing std::bad_alloc";
#endif
  test::MapTempDir dir;
  const std::string path = dir.Path("crafted.vdb");
  test::WriteBytes(path, test::Sealed(test::ReadBytes(std::string(UGS_SOURCE_DIR) +
                                                      "/tests/fixtures/fuzz/map_zip_size_7e18.vdb")));
  EXPECT_TRUE(test::FailsWith([&] { ReadMapFile(path); }, path, {}));
}

}  // namespace
}  // namespace ugs
