#include "ugs/formats/image.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <filesystem>
#include <numbers>
#include <random>
#include <string>

#include "test_util.h"
#include "ugs/formats/error.h"

namespace ugs {
namespace {

namespace fs = std::filesystem;
using test::TempDir;
using test::WriteText;

// Binary PNM (P5 grey, P6 RGB), written by hand so that the test knows the
// exact bytes and channel order on disk. 16-bit samples are big-endian.
void WritePnm(const std::string& path, int width, int height, int channels, int max_value,
              const std::vector<int>& samples) {
  std::string bytes = std::string(channels == 1 ? "P5" : "P6") + "\n" + std::to_string(width) +
                      " " + std::to_string(height) + "\n" + std::to_string(max_value) + "\n";
  for (const int sample : samples) {
    if (max_value > 255) bytes.push_back(char(sample >> 8));
    bytes.push_back(char(sample & 0xff));
  }
  WriteText(path, bytes);
}

TEST(ImageTest, ReadsRgbInFileOrderScaledToUnit) {
  const TempDir dir;
  const std::string path = dir.File("rgb.ppm");
  WritePnm(path, 2, 1, 3, 255, {255, 0, 51, 0, 102, 255});
  const Image image = ReadImage(path);
  ASSERT_EQ(image.width, 2);
  ASSERT_EQ(image.height, 1);
  ASSERT_EQ(image.channels, 3);
  EXPECT_EQ(image.at(0, 0, 0), 1.f);
  EXPECT_EQ(image.at(0, 0, 1), 0.f);
  EXPECT_NEAR(image.at(0, 0, 2), 0.2f, 1e-7);
  EXPECT_NEAR(image.at(1, 0, 1), 0.4f, 1e-7);
}

TEST(ImageTest, Reads16BitImages) {
  const TempDir dir;
  const std::string grey = dir.File("grey16.pgm");
  WritePnm(grey, 3, 2, 1, 65535, {0, 65535, 32768, 1, 256, 65534});
  const Image image = ReadImage(grey);
  ASSERT_EQ(image.channels, 1);
  EXPECT_EQ(image.at(1, 0, 0), 1.f);
  EXPECT_NEAR(image.at(2, 0, 0), 32768 / 65535.f, 1e-7);
  EXPECT_NEAR(image.at(0, 1, 0), 1 / 65535.f, 1e-10);  // below 8-bit resolution

  const std::string rgb = dir.File("rgb16.ppm");
  WritePnm(rgb, 1, 1, 3, 65535, {65535, 0, 1000});
  const Image colour = ReadImage(rgb);
  EXPECT_EQ(colour.at(0, 0, 0), 1.f);
  EXPECT_NEAR(colour.at(0, 0, 2), 1000 / 65535.f, 1e-7);
}

TEST(ImageTest, PngRoundTripsAndDropsAlphaOnRead) {
  const TempDir dir;
  for (const int channels : {1, 3, 4}) {
    Image image(5, 4, channels);
    for (std::size_t i = 0; i < image.data.size(); ++i) image.data[i] = float(i % 256) / 255.f;
    const std::string path = dir.File("c" + std::to_string(channels) + ".png");
    WritePng(path, image);
    const Image read = ReadImage(path);
    ASSERT_EQ(read.width, 5);
    ASSERT_EQ(read.height, 4);
    ASSERT_EQ(read.channels, channels == 4 ? 3 : channels);
    for (int y = 0; y < 4; ++y) {
      for (int x = 0; x < 5; ++x) {
        for (int c = 0; c < read.channels; ++c) {
          EXPECT_NEAR(read.at(x, y, c), image.at(x, y, c), 1e-7) << x << "," << y << "," << c;
        }
      }
    }
  }
}

TEST(ImageTest, PngClampsToUnitRange) {
  const TempDir dir;
  Image image(3, 1, 1);
  image.data = {-0.5f, 0.4f, 1.7f};
  const std::string path = dir.File("clamp.png");
  WritePng(path, image);
  const Image read = ReadImage(path);
  EXPECT_EQ(read.data[0], 0.f);
  EXPECT_NEAR(read.data[1], 102 / 255.f, 1e-7);
  EXPECT_EQ(read.data[2], 1.f);
}

TEST(ImageTest, ErrorsNameTheFile) {
  const TempDir dir;
  const std::string missing = (dir.path() / "missing.png").string();
  try {
    ReadImage(missing);
    ADD_FAILURE() << "no error";
  } catch (const FormatError& e) {
    EXPECT_EQ(e.file(), missing);
    EXPECT_NE(std::string(e.what()).find("does not exist"), std::string::npos);
  }
  const std::string garbage = dir.File("garbage.png");
  WriteText(garbage, "this is not a png");
  EXPECT_THROW(ReadImage(garbage), FormatError);

  Image image(2, 2, 3);
  EXPECT_THROW(WritePng((dir.path() / "no_such_folder" / "x.png").string(), image), FormatError);
  EXPECT_THROW(WritePng(dir.File("x.png"), Image(2, 2, 2)), std::invalid_argument);
  Image inconsistent(2, 2, 3);
  inconsistent.data.pop_back();
  EXPECT_THROW(WritePng(dir.File("x.png"), inconsistent), std::invalid_argument);
}

// cv::imread chooses a decoder by content; some of Debian's abort on bad
// input. The fuzz_png reproducer: a broken PNG signature with "DICM" at byte
// 128, which OpenCV handed to GDCM's DICOM reader (an assertion, SIGABRT).
TEST(ImageTest, RefusesFormatsOtherThanPngJpegAndPnmByTheirFirstBytes) {
  const TempDir dir;
  std::string dicom_like = "\x89PNG\r\n\x1a\x89";
  dicom_like.resize(128, '\x86');
  dicom_like += "DICM";
  const std::string path = dir.File("dicom_like.png");
  WriteText(path, dicom_like);
  try {
    ReadImage(path);
    ADD_FAILURE() << "no error";
  } catch (const FormatError& e) {
    EXPECT_EQ(e.file(), path);
    EXPECT_EQ(e.field(), "signature");
    EXPECT_NE(std::string(e.what()).find("89 50 4e 47 0d 0a 1a 89"), std::string::npos) << e.what();
  }
  // A valid 1x1 24-bit BMP (which OpenCV decodes) is refused too, whatever
  // its name: photos come as PNG or JPEG.
  const auto le = [](std::uint32_t v, int bytes) {
    std::string out;
    for (int i = 0; i < bytes; ++i) out.push_back(char((v >> (8 * i)) & 0xff));
    return out;
  };
  const std::string bmp_bytes = "BM" + le(58, 4) + le(0, 4) + le(54, 4) + le(40, 4) + le(1, 4) + le(1, 4) +
                                le(1, 2) + le(24, 2) + le(0, 4) + le(4, 4) + le(2835, 4) + le(2835, 4) +
                                le(0, 4) + le(0, 4) + std::string("\x1e\x14\x0a\x00", 4);
  const std::string bmp = dir.File("photo.jpg");
  WriteText(bmp, bmp_bytes);
  EXPECT_THROW(ReadImage(bmp), FormatError);
  const std::string empty = dir.File("empty.png");
  WriteText(empty, "");
  try {
    ReadImage(empty);
    ADD_FAILURE() << "no error";
  } catch (const FormatError& e) {
    EXPECT_NE(std::string(e.what()).find("first bytes: none"), std::string::npos) << e.what();
  }
}

TEST(ImageTest, ExrRoundTripsEveryChannelAsFloat) {
  const TempDir dir;
  const int width = 7, height = 5;
  std::mt19937 rng(5);
  std::normal_distribution<float> normal(0, 100);
  std::vector<ExrChannel> channels;
  for (const char* name : {"R", "G", "B", "depth"}) {
    ExrChannel channel{name, std::vector<float>(width * height)};
    for (float& v : channel.values) v = normal(rng);
    channels.push_back(channel);
  }
  channels[3].values[0] = 1e30f;  // floats, not halves
  const std::string path = dir.File("out.exr");
  WriteExr(path, width, height, channels);

  int read_width = 0, read_height = 0;
  const std::vector<ExrChannel> read = ReadExr(path, &read_width, &read_height);
  EXPECT_EQ(read_width, width);
  EXPECT_EQ(read_height, height);
  ASSERT_EQ(read.size(), 4u);
  // OpenEXR keeps channels sorted by name.
  EXPECT_EQ(read[0].name, "B");
  EXPECT_EQ(read[1].name, "G");
  EXPECT_EQ(read[2].name, "R");
  EXPECT_EQ(read[3].name, "depth");
  EXPECT_EQ(read[0].values, channels[2].values);
  EXPECT_EQ(read[3].values, channels[3].values);
}

TEST(ImageTest, ExrErrors) {
  const TempDir dir;
  int w = 0, h = 0;
  const std::string missing = (dir.path() / "missing.exr").string();
  try {
    ReadExr(missing, &w, &h);
    ADD_FAILURE() << "no error";
  } catch (const FormatError& e) {
    EXPECT_EQ(e.file(), missing);
  }
  const std::string garbage = dir.File("garbage.exr");
  WriteText(garbage, "not an exr file at all");
  EXPECT_THROW(ReadExr(garbage, &w, &h), FormatError);
  EXPECT_THROW(ReadExr(garbage, nullptr, &h), std::invalid_argument);

  const std::vector<ExrChannel> one = {{"Y", std::vector<float>(6)}};
  EXPECT_THROW(WriteExr((dir.path() / "no_folder" / "x.exr").string(), 3, 2, one), FormatError);
  EXPECT_THROW(WriteExr(dir.File("x.exr"), 4, 2, one), std::invalid_argument);
  EXPECT_THROW(WriteExr(dir.File("x.exr"), 3, 2, {one[0], one[0]}), std::invalid_argument);
  EXPECT_THROW(WriteExr(dir.File("x.exr"), 3, 2, {}), std::invalid_argument);
}

// A smooth checkerboard: sharp edges would measure bilinear interpolation
// rather than geometry. With this period, interpolation alone leaves a mean
// error of about 0.0003, and a 0.2 px misplacement doubles it.
float Checker(double u, double v) {
  constexpr double kPeriod = 64;
  return float(0.5 + 0.5 * std::sin(2 * std::numbers::pi * u / kPeriod) *
                         std::sin(2 * std::numbers::pi * v / kPeriod));
}

// Photographs the straight checkerboard through a strongly distorting
// (pincushion) lens, undistorts, and compares with the straight board where
// the lens saw it; the rest of the output must be black.
TEST(ImageTest, UndistortRecoversStraightCheckerboard) {
  PinholeCamera camera;
  camera.width = 320;
  camera.height = 240;
  camera.fx = camera.fy = 220;
  camera.cx = 159.5;
  camera.cy = 119.5;
  camera.distortion = {0.25, 0.05, 0.002, -0.001, 0};
  const PinholeCamera pinhole = camera.WithoutDistortion();

  Image distorted(camera.width, camera.height, 1);
  for (int y = 0; y < camera.height; ++y) {
    for (int x = 0; x < camera.width; ++x) {
      const Eigen::Vector2d n = camera.Unproject({x, y});
      const Eigen::Vector2d straight = pinhole.Project({n.x(), n.y(), 1});
      distorted.at(x, y, 0) = Checker(straight.x(), straight.y());
    }
  }
  const Image undistorted = UndistortImage(distorted, camera);

  double error = 0, distorted_error = 0;
  int count = 0;
  for (int y = 0; y < camera.height; ++y) {
    for (int x = 0; x < camera.width; ++x) {
      const Eigen::Vector2d source = camera.Project(
          Eigen::Vector3d((x - camera.cx) / camera.fx, (y - camera.cy) / camera.fy, 1));
      const auto inside = [&](double margin) {
        return source.x() >= -margin && source.x() <= camera.width - 1 + margin &&
               source.y() >= -margin && source.y() <= camera.height - 1 + margin;
      };
      // Beyond the image area the output is black; within half a pixel of
      // its border it repeats the edge pixels.
      if (!inside(0.5)) {
        EXPECT_EQ(undistorted.at(x, y, 0), 0.f) << x << "," << y;
        continue;
      }
      if (!inside(0)) continue;
      error += std::abs(undistorted.at(x, y, 0) - Checker(x, y));
      distorted_error += std::abs(distorted.at(x, y, 0) - Checker(x, y));
      ++count;
    }
  }
  ASSERT_GT(count, camera.width * camera.height / 2);
  ASSERT_LT(count, camera.width * camera.height);
  EXPECT_LT(error / count, 0.0005);
  EXPECT_GT(distorted_error / count, 0.05);  // the lens did distort
}

TEST(ImageTest, UndistortChecksSizesAndPassesPinholeImagesThrough) {
  PinholeCamera camera;
  camera.width = 4;
  camera.height = 3;
  camera.fx = camera.fy = 3;
  camera.cx = 1.5;
  camera.cy = 1;
  Image image(4, 3, 2);
  image.data[5] = 0.25f;
  EXPECT_EQ(UndistortImage(image, camera).data, image.data);
  EXPECT_THROW(UndistortImage(Image(5, 3, 2), camera), std::invalid_argument);
  EXPECT_THROW(UndistortImage(image, PinholeCamera()), std::invalid_argument);
}

TEST(ImageTest, ResizeAveragesWhenShrinkingAndInterpolatesWhenEnlarging) {
  Image image(4, 2, 1);
  image.data = {0, 1, 2, 3, 4, 5, 6, 7};
  const Image half = ResizeImage(image, 2, 1);
  ASSERT_EQ(half.data.size(), 2u);
  EXPECT_FLOAT_EQ(half.data[0], (0 + 1 + 4 + 5) / 4.f);
  EXPECT_FLOAT_EQ(half.data[1], (2 + 3 + 6 + 7) / 4.f);

  Image two(2, 1, 3);
  two.data = {0, 0, 0, 1, 2, 4};
  const Image wide = ResizeImage(two, 4, 1);
  ASSERT_EQ(wide.channels, 3);
  // Pixel centres: output x maps to (x + 0.5) / 2 - 0.5 in the input.
  EXPECT_FLOAT_EQ(wide.at(0, 0, 2), 0);
  EXPECT_FLOAT_EQ(wide.at(1, 0, 2), 1);  // input x 0.25
  EXPECT_FLOAT_EQ(wide.at(2, 0, 2), 3);  // input x 0.75
  EXPECT_FLOAT_EQ(wide.at(3, 0, 2), 4);
  EXPECT_THROW(ResizeImage(image, 0, 1), std::invalid_argument);
}

TEST(ImageFoxTest, ReadsAFoxPhoto) {
  const fs::path path = test::SharedDataDir() / "fox" / "images" / "0001.jpg";
  if (!fs::exists(path)) GTEST_SKIP() << "real data absent: " << path << " (set UGS_SHARED_DATA)";
  const Image image = ReadImage(path.string());
  EXPECT_EQ(image.width, 1080);
  EXPECT_EQ(image.height, 1920);
  EXPECT_EQ(image.channels, 3);
  double sum = 0;
  for (const float v : image.data) {
    ASSERT_GE(v, 0.f);
    ASSERT_LE(v, 1.f);
    sum += v;
  }
  const double mean = sum / image.data.size();
  EXPECT_GT(mean, 0.05);
  EXPECT_LT(mean, 0.95);
}

}  // namespace
}  // namespace ugs
