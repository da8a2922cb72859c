#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <string>

#include "formats/splats/splat_test_util.h"
#include "ugs/formats/splat_io.h"

namespace ugs {
namespace {

using test::FailsWith;

// RDF (PLY) to RUB (spz) signs, as nianticlabs/spz coordinateConverter.
constexpr float kFlipPosition[3] = {1, -1, -1};
constexpr float kFlipQuaternionXyz[3] = {1, -1, -1};
constexpr float kFlipSh[15] = {-1, -1, 1, -1, 1, 1, -1, 1, -1, 1, -1, -1, 1, -1, 1};

std::uint8_t ToUint8(double x) {
  return static_cast<std::uint8_t>(std::clamp(std::round(x), 0.0, 255.0));
}

void AppendLe(std::string& out, std::uint64_t value, int bytes) {
  for (int i = 0; i < bytes; ++i) out.push_back(static_cast<char>((value >> (8 * i)) & 0xff));
}

struct SpzHeader {
  std::uint32_t version = 3;
  std::uint32_t num_points = 0;
  int sh_degree = 0;
  int fractional_bits = 12;
  int flags = 0;
};

// The attribute arrays of an .spz, filled like nianticlabs/spz packGaussians
// with PackOptions.from = RDF.
struct SpzArrays {
  std::string positions, alphas, colors, scales, rotations, sh;
};

void PackRotation(const float* wxyz, int version, std::string& out) {
  double q[4] = {wxyz[1], wxyz[2], wxyz[3], wxyz[0]};  // x y z w
  const double norm = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  for (int c = 0; c < 4; ++c) q[c] = q[c] / norm * (c < 3 ? kFlipQuaternionXyz[c] : 1.0f);
  if (version == 2) {
    const double sign = q[3] < 0 ? -127.5 : 127.5;
    for (int c = 0; c < 3; ++c) out.push_back(static_cast<char>(ToUint8(q[c] * sign + 127.5)));
    return;
  }
  int largest = 0;
  for (int c = 1; c < 4; ++c) {
    if (std::fabs(q[c]) > std::fabs(q[largest])) largest = c;
  }
  const bool negate = q[largest] < 0;
  std::uint32_t comp = static_cast<std::uint32_t>(largest);
  for (int c = 0; c < 4; ++c) {
    if (c == largest) continue;
    const std::uint32_t negative = (q[c] < 0) != negate;
    const auto mag = static_cast<std::uint32_t>(511.0f * (std::fabs(q[c]) / 0.70710678f) + 0.5f);
    comp = comp << 10 | negative << 9 | mag;
  }
  AppendLe(out, comp, 4);
}

SpzArrays Pack(const GaussianCloud& cloud, const SpzHeader& header) {
  SpzArrays a;
  const std::size_t k = static_cast<std::size_t>(cloud.num_sh_coefficients());
  const double scale = 1 << header.fractional_bits;
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    for (int d = 0; d < 3; ++d) {
      AppendLe(a.positions,
               static_cast<std::uint32_t>(
                   std::lround(kFlipPosition[d] * cloud.means[3 * i + d] * scale)),
               3);
      a.scales.push_back(static_cast<char>(ToUint8((cloud.log_scales[3 * i + d] + 10) * 16)));
      a.colors.push_back(
          static_cast<char>(ToUint8(cloud.sh[i * k * 3 + d] * (0.15 * 255) + 0.5 * 255)));
    }
    a.alphas.push_back(
        static_cast<char>(ToUint8(255.0 / (1.0 + std::exp(-cloud.opacity_logits[i])))));
    PackRotation(&cloud.rotations[4 * i], header.version, a.rotations);
    for (std::size_t coefficient = 1; coefficient < k; ++coefficient) {
      for (int c = 0; c < 3; ++c) {
        const double v = kFlipSh[coefficient - 1] * cloud.sh[(i * k + coefficient) * 3 + c];
        a.sh.push_back(static_cast<char>(std::clamp<long>(std::lround(v * 128) + 128, 0, 255)));
      }
    }
  }
  return a;
}

std::string CommonHeader(const SpzHeader& h) {
  std::string out;
  AppendLe(out, 0x5053474e, 4);
  AppendLe(out, h.version, 4);
  AppendLe(out, h.num_points, 4);
  out.push_back(static_cast<char>(h.sh_degree));
  out.push_back(static_cast<char>(h.fractional_bits));
  out.push_back(static_cast<char>(h.flags));
  return out;
}

// Versions 2 and 3: gzip of the 16-byte header and the arrays back to back.
std::string LegacySpz(const SpzHeader& h, const SpzArrays& a) {
  return test::GzipStored(CommonHeader(h) + '\0' + a.positions + a.alphas + a.colors + a.scales +
                          a.rotations + a.sh);
}

// Version 4: 32-byte header, table of contents, one zstd frame per non-empty array.
std::string NgspSpz(const SpzHeader& h, const SpzArrays& a) {
  std::vector<std::string> streams;
  std::vector<std::size_t> sizes;
  for (const std::string* array :
       {&a.positions, &a.alphas, &a.colors, &a.scales, &a.rotations, &a.sh}) {
    if (array->empty()) continue;
    streams.push_back(test::ZstdRawFrame(*array));
    sizes.push_back(array->size());
  }
  std::string out = CommonHeader(h);
  out.push_back(static_cast<char>(streams.size()));
  AppendLe(out, 32, 4);
  out.append(12, '\0');
  for (std::size_t s = 0; s < streams.size(); ++s) {
    AppendLe(out, streams[s].size(), 8);
    AppendLe(out, sizes[s], 8);
  }
  for (const std::string& stream : streams) out += stream;
  return out;
}

double Sigmoid(double x) { return 1.0 / (1.0 + std::exp(-x)); }

class SpzTest : public ::testing::Test {
 protected:
  std::string Write(const std::string& name, const std::string& bytes) {
    const std::string path = dir_.Path(name);
    test::WriteFile(path, bytes);
    return path;
  }

  // One point with every byte chosen by hand.
  static SpzArrays HandPoint(int version) {
    SpzArrays a;
    a.positions = std::string(
        "\x00\x01\x00"
        "\xff\xff\xff"
        "\x00\x00\x80",
        9);  // 256, -1, -2^23
    a.alphas = std::string(1, '\0');
    a.colors = std::string("\xff\x00\x80", 3);
    a.scales = std::string("\x00\xff\xa0", 3);  // 0, 255, 160
    if (version >= 3) {
      AppendLe(a.rotations, 1023u << 20, 4);  // largest x; y = -1/sqrt(2); z = w = 0
    } else {
      a.rotations = std::string("\xff\x00\x80", 3);
    }
    return a;
  }

  test::TempDir dir_;
};

void ExpectCloseClouds(const GaussianCloud& decoded, const GaussianCloud& cloud, int version,
                       const std::string& context) {
  ASSERT_EQ(decoded.size(), cloud.size()) << context;
  ASSERT_EQ(decoded.sh_degree, cloud.sh_degree) << context;
  EXPECT_LE(test::MaxAbsDiff(decoded.means, cloud.means), 0.5 / 4096 + 1e-6) << context;
  EXPECT_LE(test::MaxAbsDiff(decoded.log_scales, cloud.log_scales), 1.0 / 32 + 1e-5) << context;
  const std::size_t k = static_cast<std::size_t>(cloud.num_sh_coefficients());
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    EXPECT_NEAR(Sigmoid(decoded.opacity_logits[i]), Sigmoid(cloud.opacity_logits[i]),
                0.5 / 255 + 1e-6)
        << context;
    double dot = 0, norm = 0;
    for (int c = 0; c < 4; ++c) {
      dot += decoded.rotations[4 * i + c] * cloud.rotations[4 * i + c];
      norm += cloud.rotations[4 * i + c] * cloud.rotations[4 * i + c];
    }
    EXPECT_GT(std::fabs(dot) / std::sqrt(norm), version >= 3 ? 0.9999 : 0.99)
        << context << " Gaussian " << i;
    for (std::size_t j = 0; j < 3 * k; ++j) {
      const double tolerance = j < 3 ? 0.5 / (0.15 * 255) : 0.5 / 128;
      EXPECT_NEAR(decoded.sh[i * 3 * k + j], cloud.sh[i * 3 * k + j], tolerance + 1e-5)
          << context << " sh " << j;
    }
  }
}

TEST_F(SpzTest, LegacyVersionsRoundTripWithinQuantisation) {
  for (std::uint32_t version : {2u, 3u}) {
    for (int degree = 0; degree <= 3; ++degree) {
      const GaussianCloud cloud = test::RandomCloud(40, degree, 50 + degree);
      const SpzHeader header{version, 40, degree, 12, 0};
      const std::string context = std::to_string(version) + ", degree " + std::to_string(degree);
      const std::string path = Write("legacy.spz", LegacySpz(header, Pack(cloud, header)));
      ExpectCloseClouds(ReadSpz(path), cloud, static_cast<int>(version), "version " + context);
    }
  }
}

TEST_F(SpzTest, Version4RoundTripsWithinQuantisation) {
  for (int degree = 0; degree <= 3; ++degree) {
    const GaussianCloud cloud = test::RandomCloud(40, degree, 60 + degree);
    const SpzHeader header{4, 40, degree, 12, 0};
    const std::string path = Write("v4.spz", NgspSpz(header, Pack(cloud, header)));
    ExpectCloseClouds(ReadSpz(path), cloud, 4, "v4 degree " + std::to_string(degree));
  }
  const std::string empty = Write("empty.spz", NgspSpz({4, 0, 0, 12, 0}, {}));
  EXPECT_EQ(ReadSpz(empty).size(), 0u);
}

TEST_F(SpzTest, DecodesHandPackedBytesIntoRdfAxes) {
  for (std::uint32_t version : {2u, 3u}) {
    const std::string path =
        Write("hand.spz", LegacySpz({version, 1, 0, 12, 1}, HandPoint(version)));  // antialiased
    const GaussianCloud cloud = ReadSpz(path);
    ASSERT_EQ(cloud.size(), 1u);
    // spz stores RUB: y and z flip on the way to RDF.
    EXPECT_FLOAT_EQ(cloud.means[0], 256.0f / 4096);
    EXPECT_FLOAT_EQ(cloud.means[1], 1.0f / 4096);
    EXPECT_FLOAT_EQ(cloud.means[2], 2048.0f);
    EXPECT_FLOAT_EQ(cloud.log_scales[0], -10.0f);
    EXPECT_FLOAT_EQ(cloud.log_scales[1], 255.0f / 16 - 10);
    EXPECT_FLOAT_EQ(cloud.log_scales[2], 0.0f);
    EXPECT_FLOAT_EQ(cloud.sh[0], 0.5f / 0.15f);
    EXPECT_FLOAT_EQ(cloud.sh[1], -0.5f / 0.15f);
    EXPECT_FLOAT_EQ(cloud.sh[2], (128.0f / 255 - 0.5f) / 0.15f);
    EXPECT_FLOAT_EQ(cloud.opacity_logits[0], std::log(1.0f / 254));  // alpha clamped to 1/255
    const float* wxyz = cloud.rotations.data();
    if (version == 3) {
      EXPECT_NEAR(wxyz[0], 0.0f, 1e-6);
      EXPECT_NEAR(wxyz[1], 0.70710678f, 1e-6);
      EXPECT_NEAR(wxyz[2], 0.70710678f, 1e-6);  // -y in RUB
      EXPECT_NEAR(wxyz[3], 0.0f, 1e-6);
    } else {
      const float x = 1.0f, y = -1.0f, z = 128.0f / 127.5f - 1;  // RUB
      EXPECT_FLOAT_EQ(wxyz[1], x);
      EXPECT_FLOAT_EQ(wxyz[2], -y);
      EXPECT_FLOAT_EQ(wxyz[3], -z);
      EXPECT_FLOAT_EQ(wxyz[0], 0.0f);  // 1 - |xyz|^2 < 0 clamps to 0
    }
  }
}

TEST_F(SpzTest, FlipsShBandsFromRubToRdf) {
  SpzArrays a = HandPoint(3);
  a.sh = std::string(45, '\x80');
  a.sh[0] = '\xff';          // k = 1, red: 127/128 in RUB
  a.sh[3 * 2 + 1] = '\0';    // k = 3, green: -1
  a.sh[3 * 4 + 2] = '\x40';  // k = 5, blue: -0.5
  const GaussianCloud cloud = ReadSpz(Write("sh.spz", LegacySpz({3, 1, 3, 12, 0}, a)));
  ASSERT_EQ(cloud.sh_degree, 3);
  EXPECT_FLOAT_EQ(cloud.sh[1 * 3 + 0], -127.0f / 128);
  EXPECT_FLOAT_EQ(cloud.sh[3 * 3 + 1], -1.0f);
  EXPECT_FLOAT_EQ(cloud.sh[5 * 3 + 2], -0.5f);
  EXPECT_FLOAT_EQ(cloud.sh[2 * 3 + 0], 0.0f);
}

TEST_F(SpzTest, RejectsBadHeaders) {
  const SpzArrays point = HandPoint(3);
  struct Case {
    SpzHeader header;
    std::vector<std::string_view> expected;
  };
  const Case cases[] = {
      {{1, 1, 0, 12, 0}, {"version", "1 in a gzip .spz"}},
      {{5, 1, 0, 12, 0}, {"version", "5 in a gzip .spz"}},
      {{3, 1, 4, 12, 0}, {"shDegree", "unsupported SH degree 4"}},
      {{3, 1, 0, 24, 0}, {"fractionalBits", "24 is out of range"}},
      {{3, 1, 0, 12, 2}, {"flags", "extensions"}},
      {{3, 1, 0, 12, 0x80}, {"flags", "unknown header flags 128"}},
      {{3, 0x80000000u, 0, 12, 0}, {"numPoints", "2147483648 is absurd"}},
      {{3, 100000000, 0, 12, 0}, {"numPoints", "100000000 points need", "more than a"}},
  };
  for (const Case& c : cases) {
    const std::string path = Write("header.spz", LegacySpz(c.header, point));
    EXPECT_TRUE(FailsWith([&] { ReadSpz(path); }, path, c.expected)) << c.expected[1];
  }
  const std::string magic = Write("magic.spz", test::GzipStored("XXXX" + std::string(30, '\0')));
  EXPECT_TRUE(FailsWith([&] { ReadSpz(magic); }, magic, {"magic", "NGSP"}));
  const std::string neither = Write("neither.spz", "PK\x03\x04 zip");
  EXPECT_TRUE(FailsWith([&] { ReadSpz(neither); }, neither, {"magic", "not an .spz"}));
  const std::string absent = dir_.Path("absent.spz");
  EXPECT_TRUE(FailsWith([&] { ReadSpz(absent); }, absent, {"cannot open"}));
}

TEST_F(SpzTest, RejectsBrokenGzipStreams) {
  const std::string good = LegacySpz({3, 1, 0, 12, 0}, HandPoint(3));
  const std::string truncated = Write("truncated.spz", good.substr(0, good.size() - 12));
  EXPECT_TRUE(FailsWith([&] { ReadSpz(truncated); }, truncated, {"gzip", "truncated"}));

  std::string bad_crc = good;
  bad_crc[bad_crc.size() - 6] ^= 0x55;
  const std::string corrupt = Write("corrupt.spz", bad_crc);
  EXPECT_TRUE(
      FailsWith([&] { ReadSpz(corrupt); }, corrupt, {"gzip", "corrupt", "incorrect data check"}));

  const std::string trailing = Write("trailing.spz", good + "junk");
  EXPECT_TRUE(FailsWith([&] { ReadSpz(trailing); }, trailing, {"4 bytes follow the gzip stream"}));

  SpzArrays longer = HandPoint(3);
  longer.sh = "extra";
  const std::string too_long = Write("long.spz", LegacySpz({3, 1, 0, 12, 0}, longer));
  EXPECT_TRUE(
      FailsWith([&] { ReadSpz(too_long); }, too_long, {"longer than the header's point count"}));

  const std::string too_short = Write("short.spz", LegacySpz({3, 2, 0, 12, 0}, HandPoint(3)));
  EXPECT_TRUE(FailsWith([&] { ReadSpz(too_short); }, too_short,
                        {"attribute arrays", "ends after 20 of 40 bytes"}));
}

TEST_F(SpzTest, Version4RejectsBrokenStreams) {
  const SpzHeader header{4, 1, 0, 12, 0};
  const std::string good = NgspSpz(header, HandPoint(4));
  struct Case {
    std::string bytes;
    std::vector<std::string_view> expected;
  };
  std::string wrong_streams = good;
  wrong_streams[15] = 6;
  std::string wrong_toc = good;
  wrong_toc[32 + 16 + 8] = 2;  // alphas: 2 bytes for one point
  std::string past_end = good;
  past_end[32 + 4 * 16] = '\x7f';  // rotations: compressed size beyond the file
  std::string bad_offset = good;
  bad_offset[16] = 8;
  std::string version3 = good;
  version3[4] = 3;
  // The streams start at 32 + 5 * 16 = 112: positions (9 bytes, a 21-byte
  // raw frame), then alphas at 133.
  std::string garbage = good;
  garbage[112 + 1] ^= 0x40;  // positions frame magic
  std::string content_size = good;
  content_size[133 + 5] = 2;  // alphas frame claims 2 bytes
  std::string bad_block = good;
  bad_block[112 + 9] |= 0x06;  // positions block type 3 (reserved)
  const Case cases[] = {
      {good.substr(0, 20), {"header", "less than the 32-byte version-4 header"}},
      {wrong_streams, {"numStreams", "6 but 5"}},
      {wrong_toc, {"stream alphas", "says 2 bytes", "need 1"}},
      {past_end, {"stream rotations", "past the end"}},
      {bad_offset, {"tocByteOffset", "8"}},
      {garbage, {"stream positions", "not a zstd frame"}},
      {content_size, {"stream alphas", "zstd frame holds 2 bytes, expected 1"}},
      {bad_block, {"stream positions", "zstd: "}},
      {good + "x", {"streams", "1 bytes follow the last stream"}},
      {version3, {"version", "3 with an uncompressed header"}},
  };
  for (const Case& c : cases) {
    const std::string path = Write("broken_v4.spz", c.bytes);
    EXPECT_TRUE(FailsWith([&] { ReadSpz(path); }, path, c.expected)) << c.expected[0];
  }
}

}  // namespace
}  // namespace ugs
