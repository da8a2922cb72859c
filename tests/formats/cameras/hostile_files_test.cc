// Files built to exhaust memory, stack or time (absurd sizes, decompression
// bombs, deep nesting) are refused with the file and the field named, before
// anything is allocated from the claim (docs/formats.md, "Caps").
#include <gtest/gtest.h>

#include <fstream>
#include <string>
#include <string_view>
#include <vector>
#include <zlib.h>

#include "test_util.h"
#include "ugs/formats/camera_set.h"
#include "ugs/formats/error.h"
#include "ugs/formats/image.h"
#include "ugs/formats/queries.h"
#include "ugs/formats/results.h"

namespace ugs {
namespace {

using test::TempDir;
using test::WriteText;

// Runs fn, which must throw a FormatError naming file and field whose
// message holds every part; returns the message for the log.
template <typename Fn>
::testing::AssertionResult FailsWith(Fn&& fn, const std::string& file, const std::string& field,
                                     const std::vector<std::string_view>& parts = {}) {
  try {
    fn();
  } catch (const FormatError& e) {
    const std::string what = e.what();
    if (e.file() != file) return ::testing::AssertionFailure() << "names file " << e.file() << ": " << what;
    if (e.field() != field) return ::testing::AssertionFailure() << "names field " << e.field() << ": " << what;
    for (std::string_view part : parts) {
      if (what.find(part) == std::string::npos) {
        return ::testing::AssertionFailure() << "\"" << what << "\" lacks \"" << part << "\"";
      }
    }
    return ::testing::AssertionSuccess() << what;
  } catch (const std::exception& e) {
    return ::testing::AssertionFailure() << "threw a non-FormatError: " << e.what();
  }
  return ::testing::AssertionFailure() << "did not throw";
}

constexpr const char* kPose = R"("cam_from_world": {"qvec": [1, 0, 0, 0], "tvec": [0, 0, 0]})";

std::string CameraJson(long long width, long long height) {
  return "{\"width\": " + std::to_string(width) + ", \"height\": " + std::to_string(height) +
         R"(, "fx": 2, "fy": 2, "cx": 1, "cy": 1, )" + kPose + "}";
}

TEST(HostileFilesTest, CameraJsonSizeBeyondTheCapsIsRefused) {
  const TempDir dir;
  const std::string path = dir.File("CAMERA.json");
  WriteText(path, CameraJson(kMaxImageSide + 1, 10));
  EXPECT_TRUE(FailsWith([&] { ReadCameraJson(path); }, path, "(root)", {"width is 65537", "at most 65536"}));
  WriteText(path, CameraJson(40000, 40000));
  EXPECT_TRUE(FailsWith([&] { ReadCameraJson(path); }, path, "(root)", {"40000x40000", "1600000000 pixels"}));
  WriteText(path, CameraJson(kMaxImageSide, 4096));  // exactly 2^28 pixels is accepted
  EXPECT_EQ(ReadCameraJson(path).camera.width, kMaxImageSide);
}

TEST(HostileFilesTest, QueryCameraBeyondTheCapsIsRefused) {
  const TempDir dir;
  const std::string path = dir.File("Q.json");
  WriteText(path, R"({"format": "ugs-queries", "version": 1, "queries": [{"name": "q", "image": "q.png",
      "camera": {"width": 1000000, "height": 3, "fx": 2, "fy": 2, "cx": 1, "cy": 1}, "priors": []}]})");
  try {
    ReadQueries(path);
    FAIL() << "accepted a 1000000-pixel-wide query camera";
  } catch (const FormatError& e) {
    EXPECT_EQ(e.file(), path);
    EXPECT_NE(std::string(e.what()).find("width is 1000000"), std::string::npos) << e.what();
  }
}

TEST(HostileFilesTest, ColmapCameraBeyondTheCapsIsRefused) {
  const TempDir dir;
  const std::string cameras = dir.File("sparse/cameras.txt");
  WriteText(cameras, "1 PINHOLE 2000000000 2000000000 1 1 1 1\n");
  WriteText(dir.File("sparse/images.txt"), "");
  EXPECT_TRUE(FailsWith([&] { ReadColmapModel((dir.path() / "sparse").string()); }, cameras, "line 1",
                        {"width is 2000000000"}));
}

TEST(HostileFilesTest, DeeplyNestedJsonIsRefusedBeforeItReachesTheStack) {
  const TempDir dir;
  const std::string path = dir.File("transforms.json");
  WriteText(path, std::string(100000, '[') + std::string(100000, ']'));
  EXPECT_TRUE(FailsWith([&] { ReadTransformsJson(path); }, path, "json", {"nested deeper than 64 levels"}));
  const std::string results = dir.File("R.json");
  WriteText(results, "{\"a\": " + std::string(5000, '[') + std::string(5000, ']') + "}");
  EXPECT_TRUE(FailsWith([&] { ReadResults(results); }, results, "json", {"nested deeper than 64 levels"}));
}

// Big-endian 32-bit, for PNG chunks.
std::string Be32(std::uint32_t v) {
  return {char(v >> 24), char(v >> 16), char(v >> 8), char(v)};
}

std::string PngChunk(const std::string& type, const std::string& data) {
  const std::string body = type + data;
  const uLong crc = crc32(0, reinterpret_cast<const Bytef*>(body.data()), uInt(body.size()));
  return Be32(std::uint32_t(data.size())) + body + Be32(std::uint32_t(crc));
}

// A PNG whose IHDR claims width x height RGB8, with one tiny IDAT.
std::string BombPng(std::uint32_t width, std::uint32_t height) {
  const std::string ihdr = Be32(width) + Be32(height) + std::string{8, 2, 0, 0, 0};
  std::string idat(64, '\0');
  uLongf size = uLongf(idat.size());
  const char row[4] = {0, 0, 0, 0};
  compress(reinterpret_cast<Bytef*>(idat.data()), &size, reinterpret_cast<const Bytef*>(row), sizeof(row));
  idat.resize(size);
  return std::string("\x89PNG\r\n\x1a\n", 8) + PngChunk("IHDR", ihdr) + PngChunk("IDAT", idat) +
         PngChunk("IEND", "");
}

TEST(HostileFilesTest, PngDecompressionBombIsRefusedFromItsHeader) {
  const TempDir dir;
  const std::string path = dir.File("bomb.png");
  WriteText(path, BombPng(60000, 4000));  // 720 MB of pixels from ~100 bytes
  EXPECT_TRUE(FailsWith([&] { ReadImage(path); }, path, "IHDR", {"60000x4000", "decompression bomb"}));
  WriteText(path, BombPng(100000, 1));
  EXPECT_TRUE(FailsWith([&] { ReadImage(path); }, path, "IHDR", {"100000x1", "beyond the caps"}));
  WriteText(path, std::string("\x89PNG\r\n\x1a\n", 8) + "trunc");
  EXPECT_TRUE(FailsWith([&] { ReadImage(path); }, path, "IHDR", {"missing or truncated"}));
}

// A real EXR whose dataWindow box is rewritten to (0, 0)-(max_x, max_y).
std::string ExrWithDataWindow(const TempDir& dir, int max_x, int max_y) {
  const std::string path = dir.File("small.exr");
  WriteExr(path, 4, 3, {{"Y", std::vector<float>(12, 0.5f)}});
  std::string bytes = test::ReadText(path);
  const std::string key("dataWindow\0box2i\0", 17);
  const std::size_t at = bytes.find(key);
  EXPECT_NE(at, std::string::npos);
  const std::size_t box = at + key.size() + 4 + 8;  // after the attribute size and min.x, min.y
  for (int k = 0; k < 2; ++k) {
    const int v = k == 0 ? max_x : max_y;
    for (int b = 0; b < 4; ++b) bytes[box + 4 * k + b] = char((v >> (8 * b)) & 0xff);
  }
  return bytes;
}

TEST(HostileFilesTest, ExrSizeIsCheckedAgainstTheFileAndTheCapsBeforeAllocating) {
  const TempDir dir;
  const std::string path = dir.File("bomb.exr");
  int width = 0, height = 0;
  // Within the side caps, but 4000 x 4000 floats from a ~400-byte file.
  WriteText(path, ExrWithDataWindow(dir, 3999, 3999));
  EXPECT_TRUE(FailsWith([&] { ReadExr(path, &width, &height); }, path, "dataWindow",
                        {"4000x4000", "needs 64000000 bytes but the file has"}));
  // Beyond the side cap: OpenEXR's own header check (set to our caps) refuses it.
  WriteText(path, ExrWithDataWindow(dir, 99999, 2));
  try {
    ReadExr(path, &width, &height);
    FAIL() << "accepted a 100000-pixel-wide EXR";
  } catch (const FormatError& e) {
    EXPECT_EQ(e.file(), path);
    EXPECT_TRUE(e.field() == "exr" || e.field() == "dataWindow") << e.what();
  }
}

// Found by fuzz_exr (a timeout): an attribute whose size claims 2 GiB made
// OpenEXR's header reader allocate and zero it before anything else. The
// header is walked first now, each attribute's size against the bytes left.
TEST(HostileFilesTest, ExrAttributeSizeBeyondTheFileIsRefusedBeforeOpenExrReadsIt) {
  const TempDir dir;
  const std::string good = dir.File("good.exr");
  WriteExr(good, 4, 3, {{"uncertainty", std::vector<float>(12, 0.25f)}});
  std::string bytes = test::ReadText(good);
  const std::string key("screenWindowWidth\0float\0", 24);
  const std::size_t at = bytes.find(key);
  ASSERT_NE(at, std::string::npos);
  bytes.replace(at + key.size(), 4, std::string("\xff\xff\xff\x7f", 4));
  const std::string path = dir.File("bomb.exr");
  WriteText(path, bytes);
  int width = 0, height = 0;
  EXPECT_TRUE(FailsWith([&] { ReadExr(path, &width, &height); }, path, "screenWindowWidth",
                        {"attribute of 2147483647 bytes, but only"}));
  WriteText(path, bytes.substr(0, 20));
  EXPECT_TRUE(FailsWith([&] { ReadExr(path, &width, &height); }, path, "header", {"runs past"}));
}

}  // namespace
}  // namespace ugs
