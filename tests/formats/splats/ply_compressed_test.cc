#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>

#include "formats/splats/splat_test_util.h"
#include "ugs/formats/splat_io.h"

namespace ugs {
namespace {

using test::BuildPly;
using test::FailsWith;
using test::PlyElementSpec;
using test::PlyEncoding;

constexpr const char* kChunkNames[] = {
    "min_x",       "min_y",       "min_z",       "max_x",       "max_y",       "max_z",
    "min_scale_x", "min_scale_y", "min_scale_z", "max_scale_x", "max_scale_y", "max_scale_z",
    "min_r",       "min_g",       "min_b",       "max_r",       "max_g",       "max_b"};

double Sigmoid(double x) { return 1.0 / (1.0 + std::exp(-x)); }

std::uint32_t PackUnorm(double value, int bits) {
  const double t = (1 << bits) - 1;
  return static_cast<std::uint32_t>(std::clamp(std::floor(value * t + 0.5), 0.0, t));
}

double Normalize(double x, double lo, double hi) {
  if (x <= lo) return 0;
  if (x >= hi) return 1;
  return hi - lo < 0.00001 ? 0 : (x - lo) / (hi - lo);
}

// The writer side of the format, after playcanvas/splat-transform
// src/lib/writers/compressed-chunk.ts (and SuperSplat's SH quantisation).
class CompressedEncoder {
 public:
  CompressedEncoder(const GaussianCloud& cloud, bool chunk_colours)
      : cloud_(cloud), chunk_colours_(chunk_colours) {}

  std::vector<PlyElementSpec> Encode() {
    PlyElementSpec chunk{"chunk", {}, {}};
    for (int c = 0; c < (chunk_colours_ ? 18 : 12); ++c)
      chunk.columns.push_back({"float", kChunkNames[c]});
    PlyElementSpec vertex{"vertex",
                          {{"uint", "packed_position"},
                           {"uint", "packed_rotation"},
                           {"uint", "packed_scale"},
                           {"uint", "packed_color"}},
                          {}};
    const std::size_t n = cloud_.size();
    for (std::size_t begin = 0; begin < n; begin += 256) {
      const std::size_t end = std::min(n, begin + 256);
      std::vector<double> bounds = Bounds(begin, end);
      for (std::size_t i = begin; i < end; ++i) vertex.rows.push_back(PackVertex(i, bounds));
      bounds.resize(chunk.columns.size());
      chunk.rows.push_back(bounds);
    }
    std::vector<PlyElementSpec> elements = {chunk, vertex};
    if (cloud_.sh_degree > 0) elements.push_back(ShElement());
    return elements;
  }

  double Colour(std::size_t i, int c) const {
    return cloud_.sh[i * 3 * cloud_.num_sh_coefficients() + c] * kShC0 + 0.5;
  }

 private:
  // min_x .. max_b for Gaussians [begin, end), scales clamped to +-20.
  std::vector<double> Bounds(std::size_t begin, std::size_t end) const {
    std::vector<double> b(18);
    for (int d = 0; d < 3; ++d) {
      b[d] = b[6 + d] = b[12 + d] = std::numeric_limits<double>::infinity();
      b[3 + d] = b[9 + d] = b[15 + d] = -std::numeric_limits<double>::infinity();
      for (std::size_t i = begin; i < end; ++i) {
        b[d] = std::min<double>(b[d], cloud_.means[3 * i + d]);
        b[3 + d] = std::max<double>(b[3 + d], cloud_.means[3 * i + d]);
        b[6 + d] = std::min<double>(b[6 + d], cloud_.log_scales[3 * i + d]);
        b[9 + d] = std::max<double>(b[9 + d], cloud_.log_scales[3 * i + d]);
        b[12 + d] = std::min(b[12 + d], Colour(i, d));
        b[15 + d] = std::max(b[15 + d], Colour(i, d));
      }
      b[6 + d] = std::clamp(b[6 + d], -20.0, 20.0);
      b[9 + d] = std::clamp(b[9 + d], -20.0, 20.0);
      // The format stores float bounds; decode against the same rounding.
      for (int o : {0, 3, 6, 9, 12, 15}) b[o + d] = static_cast<float>(b[o + d]);
    }
    return b;
  }

  std::uint32_t Pack111011(double x, double y, double z) const {
    return PackUnorm(x, 11) << 21 | PackUnorm(y, 10) << 11 | PackUnorm(z, 11);
  }

  std::uint32_t PackRotation(const float* wxyz) const {
    double q[4];
    double norm = 0;
    for (int c = 0; c < 4; ++c) norm += wxyz[c] * wxyz[c];
    for (int c = 0; c < 4; ++c) q[c] = wxyz[c] / std::sqrt(norm);
    int largest = 0;
    for (int c = 1; c < 4; ++c) {
      if (std::fabs(q[c]) > std::fabs(q[largest])) largest = c;
    }
    if (q[largest] < 0) {
      for (double& c : q) c = -c;
    }
    std::uint32_t result = static_cast<std::uint32_t>(largest);
    for (int c = 0; c < 4; ++c) {
      if (c != largest) result = result << 10 | PackUnorm(q[c] * std::sqrt(2.0) * 0.5 + 0.5, 10);
    }
    return result;
  }

  std::vector<double> PackVertex(std::size_t i, const std::vector<double>& b) const {
    const float* m = &cloud_.means[3 * i];
    const float* s = &cloud_.log_scales[3 * i];
    auto colour = [&](int c) {
      return chunk_colours_ ? Normalize(Colour(i, c), b[12 + c], b[15 + c]) : Colour(i, c);
    };
    const std::uint32_t color = PackUnorm(colour(0), 8) << 24 | PackUnorm(colour(1), 8) << 16 |
                                PackUnorm(colour(2), 8) << 8 |
                                PackUnorm(Sigmoid(cloud_.opacity_logits[i]), 8);
    return {
        static_cast<double>(Pack111011(Normalize(m[0], b[0], b[3]), Normalize(m[1], b[1], b[4]),
                                       Normalize(m[2], b[2], b[5]))),
        static_cast<double>(PackRotation(&cloud_.rotations[4 * i])),
        static_cast<double>(Pack111011(Normalize(s[0], b[6], b[9]), Normalize(s[1], b[7], b[10]),
                                       Normalize(s[2], b[8], b[11]))),
        static_cast<double>(color)};
  }

  // f_rest_j channel-major (j = c * (K - 1) + k - 1), byte = trunc((v / 8 + 0.5) * 256).
  PlyElementSpec ShElement() const {
    const std::size_t k = static_cast<std::size_t>(cloud_.num_sh_coefficients());
    PlyElementSpec sh{"sh", {}, {}};
    for (std::size_t j = 0; j < 3 * (k - 1); ++j)
      sh.columns.push_back({"uchar", "f_rest_" + std::to_string(j)});
    for (std::size_t i = 0; i < cloud_.size(); ++i) {
      std::vector<double> row;
      for (std::size_t j = 0; j < 3 * (k - 1); ++j) {
        const double v = cloud_.sh[(i * k + j % (k - 1) + 1) * 3 + j / (k - 1)];
        row.push_back(std::clamp(std::trunc((v / 8 + 0.5) * 256), 0.0, 255.0));
      }
      sh.rows.push_back(row);
    }
    return sh;
  }

  const GaussianCloud& cloud_;
  bool chunk_colours_;
};

class CompressedPlyTest : public ::testing::Test {
 protected:
  std::string Write(const std::string& name, const std::vector<PlyElementSpec>& elements,
                    PlyEncoding encoding = PlyEncoding::kLittleEndian) {
    const std::string path = dir_.Path(name);
    test::WriteFile(path, BuildPly(elements, encoding));
    return path;
  }

  // One chunk with simple bounds (position [-1, 3], log scale [-5, -1],
  // colour [0.25, 0.75]) and the given packed vertices.
  std::vector<PlyElementSpec> OneChunk(const std::vector<std::vector<double>>& vertices,
                                       int chunk_props = 18) {
    PlyElementSpec chunk{
        "chunk",
        {},
        {{-1, -1, -1, 3, 3, 3, -5, -5, -5, -1, -1, -1, 0.25, 0.25, 0.25, 0.75, 0.75, 0.75}}};
    chunk.rows[0].resize(chunk_props);
    for (int c = 0; c < chunk_props; ++c) chunk.columns.push_back({"float", kChunkNames[c]});
    PlyElementSpec vertex{"vertex",
                          {{"uint", "packed_position"},
                           {"uint", "packed_rotation"},
                           {"uint", "packed_scale"},
                           {"uint", "packed_color"}},
                          vertices};
    return {chunk, vertex};
  }

  test::TempDir dir_;
};

TEST_F(CompressedPlyTest, DecodesPositionScaleAndColourBits) {
  const double position = (2047u << 21) | (0u << 11) | 1023u;
  const double scale = (0u << 21) | (1023u << 11) | 2047u;
  const double colour = 0xff00807fu;
  const std::string path = Write("bits.ply", OneChunk({{position, 0, scale, colour}}));
  const GaussianCloud cloud = ReadCompressedPly(path);
  ASSERT_EQ(cloud.size(), 1u);
  EXPECT_EQ(cloud.sh_degree, 0);
  EXPECT_FLOAT_EQ(cloud.means[0], 3.0f);
  EXPECT_FLOAT_EQ(cloud.means[1], -1.0f);
  EXPECT_FLOAT_EQ(cloud.means[2], static_cast<float>(-1.0 + 4.0 * 1023.0 / 2047.0));
  EXPECT_FLOAT_EQ(cloud.log_scales[0], -5.0f);
  EXPECT_FLOAT_EQ(cloud.log_scales[1], -1.0f);
  EXPECT_FLOAT_EQ(cloud.log_scales[2], -1.0f);
  EXPECT_FLOAT_EQ(cloud.sh[0], static_cast<float>((0.75 - 0.5) / kShC0));
  EXPECT_FLOAT_EQ(cloud.sh[1], static_cast<float>((0.25 - 0.5) / kShC0));
  EXPECT_FLOAT_EQ(cloud.sh[2], static_cast<float>((0.25 + 0.5 * 128.0 / 255.0 - 0.5) / kShC0));
  EXPECT_FLOAT_EQ(cloud.opacity_logits[0], static_cast<float>(std::log(127.0 / 128.0)));
}

TEST_F(CompressedPlyTest, ColourIsUnscaledWithoutChunkColourBounds) {
  const std::string path = Write("no_colour_bounds.ply", OneChunk({{0, 0, 0, 0xff0080ffu}}, 12));
  const GaussianCloud cloud = ReadCompressedPly(path);
  EXPECT_FLOAT_EQ(cloud.sh[0], static_cast<float>(0.5 / kShC0));
  EXPECT_FLOAT_EQ(cloud.sh[1], static_cast<float>(-0.5 / kShC0));
  EXPECT_FLOAT_EQ(cloud.sh[2], static_cast<float>((128.0 / 255.0 - 0.5) / kShC0));
}

TEST_F(CompressedPlyTest, ClampsOpacityZeroAndOneToFiniteLogits) {
  const std::string path = Write("alpha.ply", OneChunk({{0, 0, 0, 0x00}, {0, 0, 0, 0xff}}));
  const GaussianCloud cloud = ReadCompressedPly(path);
  const float bound = static_cast<float>(std::log((1 - 1e-6) / 1e-6));
  EXPECT_FLOAT_EQ(cloud.opacity_logits[0], -bound);
  EXPECT_FLOAT_EQ(cloud.opacity_logits[1], bound);
}

TEST_F(CompressedPlyTest, RotationStoresTheThreeSmallestInOrderAfterTheLargestIndex) {
  // Components 1023, 0, 512 decode to +1/sqrt(2), -1/sqrt(2), ~0.0007; the
  // largest, recomputed from the unit norm, is then 0.
  std::vector<std::vector<double>> vertices;
  for (std::uint32_t largest = 0; largest < 4; ++largest) {
    vertices.push_back(
        {0, static_cast<double>(largest << 30 | 1023u << 20 | 0u << 10 | 512u), 0, 0});
  }
  const GaussianCloud cloud = ReadCompressedPly(Write("rotations.ply", OneChunk(vertices)));
  const float small[3] = {static_cast<float>(0.5 * std::sqrt(2.0)),
                          static_cast<float>(-0.5 * std::sqrt(2.0)),
                          static_cast<float>((512.0 / 1023.0 - 0.5) * std::sqrt(2.0))};
  for (int largest = 0; largest < 4; ++largest) {
    const float* wxyz = &cloud.rotations[4 * largest];
    EXPECT_EQ(wxyz[largest], 0.0f) << largest;
    for (int c = 0, r = 0; c < 4; ++c) {
      if (c != largest) {
        EXPECT_FLOAT_EQ(wxyz[c], small[r++]) << largest << " " << c;
      }
    }
  }
}

TEST_F(CompressedPlyTest, RoundTripsWithinQuantisation) {
  for (int degree = 0; degree <= 3; ++degree) {
    for (bool chunk_colours : {true, false}) {
      GaussianCloud cloud =
          test::RandomCloud(600, degree, 30 + degree);  // 3 chunks, the last partial
      if (!chunk_colours) {  // without bounds the colour itself must lie in [0, 1]
        for (std::size_t i = 0; i < cloud.size(); ++i) {
          for (int c = 0; c < 3; ++c) cloud.sh[i * 3 * cloud.num_sh_coefficients() + c] *= 0.5f;
        }
      }
      const std::string context =
          "degree " + std::to_string(degree) + (chunk_colours ? " bounds" : " no bounds");
      CompressedEncoder encoder(cloud, chunk_colours);
      const std::vector<PlyElementSpec> elements = encoder.Encode();
      const GaussianCloud decoded = ReadCompressedPly(Write("roundtrip.ply", elements));
      ASSERT_EQ(decoded.size(), cloud.size()) << context;
      ASSERT_EQ(decoded.sh_degree, degree) << context;
      const std::size_t k = static_cast<std::size_t>(cloud.num_sh_coefficients());
      for (std::size_t i = 0; i < cloud.size(); ++i) {
        const std::vector<double>& b = elements[0].rows[i / 256];
        for (int d = 0; d < 3; ++d) {
          const double steps = d == 1 ? 1023 : 2047;
          EXPECT_NEAR(decoded.means[3 * i + d], cloud.means[3 * i + d],
                      (b[3 + d] - b[d]) / steps / 2 + 1e-5)
              << context;
          EXPECT_NEAR(decoded.log_scales[3 * i + d], cloud.log_scales[3 * i + d],
                      (b[9 + d] - b[6 + d]) / steps / 2 + 1e-5)
              << context;
          const double colour_step = chunk_colours ? (b[15 + d] - b[12 + d]) / 255 : 1.0 / 255;
          EXPECT_NEAR(decoded.sh[i * 3 * k + d], cloud.sh[i * 3 * k + d],
                      colour_step / 2 / kShC0 + 1e-5)
              << context;
        }
        EXPECT_NEAR(Sigmoid(decoded.opacity_logits[i]), Sigmoid(cloud.opacity_logits[i]),
                    0.5 / 255 + 1e-6)
            << context;
        double norm = 0, plus = 0, minus = 0;
        for (int c = 0; c < 4; ++c) norm += cloud.rotations[4 * i + c] * cloud.rotations[4 * i + c];
        for (int c = 0; c < 4; ++c) {
          const double q = cloud.rotations[4 * i + c] / std::sqrt(norm);
          plus = std::max(plus, std::fabs(decoded.rotations[4 * i + c] - q));
          minus = std::max(minus, std::fabs(decoded.rotations[4 * i + c] + q));
        }
        EXPECT_LT(std::min(plus, minus), 5e-3) << context << " Gaussian " << i;
        for (std::size_t j = 3; j < 3 * k; ++j) {
          EXPECT_NEAR(decoded.sh[i * 3 * k + j], cloud.sh[i * 3 * k + j], 4.0 / 256 + 1e-6)
              << context;
        }
      }
    }
  }
}

TEST_F(CompressedPlyTest, DecodesShBytesToBucketCentresAndClampedEnds) {
  std::vector<PlyElementSpec> elements = OneChunk({{0, 0, 0, 0}});
  PlyElementSpec sh{"sh", {}, {{}}};
  for (int j = 0; j < 9; ++j) {
    sh.columns.push_back({"uchar", "f_rest_" + std::to_string(j)});
    sh.rows[0].push_back(j == 0 ? 0 : j == 1 ? 255 : j == 3 ? 128 : 100);
  }
  elements.push_back(sh);
  const GaussianCloud cloud = ReadCompressedPly(Write("sh.ply", elements));
  ASSERT_EQ(cloud.sh_degree, 1);
  // f_rest_0 = red k=1, f_rest_1 = red k=2, f_rest_3 = green k=1.
  EXPECT_FLOAT_EQ(cloud.sh[1 * 3 + 0], -4.0f);
  EXPECT_FLOAT_EQ(cloud.sh[2 * 3 + 0], 4.0f);
  EXPECT_FLOAT_EQ(cloud.sh[1 * 3 + 1], static_cast<float>(((128 + 0.5) / 256 - 0.5) * 8));
  EXPECT_FLOAT_EQ(cloud.sh[3 * 3 + 2], static_cast<float>(((100 + 0.5) / 256 - 0.5) * 8));
}

TEST_F(CompressedPlyTest, ReadsBigEndianAndAscii) {
  const std::vector<PlyElementSpec> elements = OneChunk({{(2047u << 21), 0, 0, 0xff0000ffu}});
  for (auto encoding : {PlyEncoding::kBigEndian, PlyEncoding::kAscii}) {
    const GaussianCloud cloud = ReadCompressedPly(Write("encodings.ply", elements, encoding));
    EXPECT_FLOAT_EQ(cloud.means[0], 3.0f);
    EXPECT_FLOAT_EQ(cloud.sh[0], static_cast<float>(0.25 / kShC0));
  }
}

TEST_F(CompressedPlyTest, RejectsInconsistentLayouts) {
  std::vector<PlyElementSpec> elements =
      OneChunk(std::vector<std::vector<double>>(300, {0, 0, 0, 0}));
  std::string path = Write("chunks.ply", elements);
  EXPECT_TRUE(FailsWith([&] { ReadCompressedPly(path); }, path,
                        {"element chunk", "1 chunks but 300 vertices need 2"}));

  elements = OneChunk({{0, 0, 0, 0}});
  elements[1].columns[1].name = "packed_rot";
  path = Write("missing.ply", elements);
  EXPECT_TRUE(FailsWith([&] { ReadCompressedPly(path); }, path,
                        {"element vertex property packed_rotation", "missing"}));

  elements = OneChunk({{0, 0, 0, 0}});
  elements[1].columns[3].type = "float";
  path = Write("float_colour.ply", elements);
  EXPECT_TRUE(FailsWith([&] { ReadCompressedPly(path); }, path,
                        {"element vertex property packed_color", "must be uint", "float"}));

  elements = OneChunk({{0, 0, 0, 0}}, 13);
  path = Write("partial_colour.ply", elements);
  EXPECT_TRUE(FailsWith([&] { ReadCompressedPly(path); }, path,
                        {"element chunk property min_g", "missing"}));

  elements = OneChunk({{0, 0, 0, 0}});
  elements.erase(elements.begin());
  path = Write("no_chunk.ply", elements);
  EXPECT_TRUE(FailsWith([&] { ReadCompressedPly(path); }, path, {"element chunk", "missing"}));
}

TEST_F(CompressedPlyTest, RejectsBadShElements) {
  std::vector<PlyElementSpec> elements = OneChunk({{0, 0, 0, 0}, {0, 0, 0, 0}});
  PlyElementSpec sh{"sh", {}, {std::vector<double>(10, 0.0), std::vector<double>(10, 0.0)}};
  for (int j = 0; j < 10; ++j) sh.columns.push_back({"uchar", "f_rest_" + std::to_string(j)});
  elements.push_back(sh);
  std::string path = Write("sh10.ply", elements);
  EXPECT_TRUE(FailsWith([&] { ReadCompressedPly(path); }, path, {"element sh", "10 properties"}));

  elements.back().columns.pop_back();
  for (auto& row : elements.back().rows) row.pop_back();
  elements.back().columns[4].type = "float";
  path = Write("sh_float.ply", elements);
  EXPECT_TRUE(FailsWith([&] { ReadCompressedPly(path); }, path,
                        {"element sh property f_rest_4", "must be uchar"}));

  elements.back().columns[4].type = "uchar";
  elements.back().rows.pop_back();
  path = Write("sh_count.ply", elements);
  EXPECT_TRUE(FailsWith([&] { ReadCompressedPly(path); }, path,
                        {"element sh", "1 records but element vertex has 2"}));
}

TEST_F(CompressedPlyTest, RejectsNonFiniteBoundsAndTruncation) {
  std::vector<PlyElementSpec> elements = OneChunk({{0, 0, 0, 0}});
  elements[0].rows[0][1] = std::numeric_limits<double>::quiet_NaN();
  std::string path = Write("nan.ply", elements);
  EXPECT_TRUE(FailsWith([&] { ReadCompressedPly(path); }, path,
                        {"element chunk property min_y", "chunk 0", "not finite"}));

  const std::string good =
      BuildPly(OneChunk({{0, 0, 0, 0}, {1, 1, 1, 1}}), PlyEncoding::kLittleEndian);
  path = dir_.Path("truncated.ply");
  test::WriteFile(path, good.substr(0, good.size() - 3));
  EXPECT_TRUE(FailsWith([&] { ReadCompressedPly(path); }, path, {"element vertex", "truncated"}));
}

}  // namespace
}  // namespace ugs
