// The real splat files in the shared data folder (never copied into the
// repository): counts, finiteness, and the cross-check that the .spz and
// the compressed PLY of the same scene decode to the same Gaussians.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>

#include "formats/splats/splat_test_util.h"
#include "ugs/formats/splat_io.h"

namespace ugs {
namespace {

#define UGS_REQUIRE_REAL_FILE(path, name)                                                       \
  const std::string path = test::SharedSplatPath(name);                                         \
  if (path.empty()) {                                                                           \
    GTEST_SKIP()                                                                                \
        << "real data splats/" << name                                                          \
        << " not found (set UGS_SHARED_DATA or UGS_SHARED_DATA_DIR to the shared data folder)"; \
  }

void ExpectLoads(const std::string& path, SplatFormat format, std::size_t count) {
  EXPECT_EQ(DetectSplatFormat(path), format);
  SplatFormat detected;
  const GaussianCloud cloud = ReadSplatFile(path, &detected);
  EXPECT_EQ(detected, format);
  EXPECT_EQ(cloud.size(), count);
  EXPECT_EQ(cloud.sh_degree, 0);
  EXPECT_EQ(cloud.Validate(), "");
}

TEST(RealSplatsTest, BikerCompressedPly) {
  UGS_REQUIRE_REAL_FILE(path, "playcanvas_biker.compressed.ply");
  ExpectLoads(path, SplatFormat::kCompressedPly, 152746);
}

TEST(RealSplatsTest, GuitarCompressedPly) {
  UGS_REQUIRE_REAL_FILE(path, "playcanvas_guitar.compressed.ply");
  ExpectLoads(path, SplatFormat::kCompressedPly, 90854);
}

TEST(RealSplatsTest, DonutInriaPlyWithoutNormalsOrFRest) {
  UGS_REQUIRE_REAL_FILE(path, "gshairlod_donut_fused.ply");
  ExpectLoads(path, SplatFormat::kInriaPly, 45624);
}

TEST(RealSplatsTest, DonutSurvivesAWriteReadRoundTrip) {
  UGS_REQUIRE_REAL_FILE(path, "gshairlod_donut_fused.ply");
  const GaussianCloud cloud = ReadInriaPly(path);
  test::TempDir dir;
  const std::string copy = dir.Path("donut.ply");
  WriteInriaPly(copy, cloud);
  const GaussianCloud again = ReadInriaPly(copy);
  EXPECT_EQ(again.means, cloud.means);
  EXPECT_EQ(again.rotations, cloud.rotations);
  EXPECT_EQ(again.sh, cloud.sh);
}

TEST(RealSplatsTest, BikerSpz) {
  UGS_REQUIRE_REAL_FILE(path, "playcanvas_biker.spz");
  ExpectLoads(path, SplatFormat::kSpz, 152746);
}

double Sigmoid(double x) { return 1.0 / (1.0 + std::exp(-x)); }

// Both files hold the same splats in the same order; they differ only by
// their quantisation (spz: 1/4096 position steps, log scales in 1/16 steps
// clamped to [-10, 5.94], colour in 1/(0.15 * 255) steps, 9-bit rotations).
TEST(RealSplatsTest, BikerSpzAndCompressedPlyDecodeToTheSameGaussians) {
  UGS_REQUIRE_REAL_FILE(spz_path, "playcanvas_biker.spz");
  UGS_REQUIRE_REAL_FILE(ply_path, "playcanvas_biker.compressed.ply");
  const GaussianCloud spz = ReadSpz(spz_path);
  const GaussianCloud ply = ReadCompressedPly(ply_path);
  ASSERT_EQ(spz.size(), ply.size());

  float lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
  for (std::size_t i = 0; i < ply.size(); ++i) {
    for (int d = 0; d < 3; ++d) {
      lo[d] = std::min(lo[d], ply.means[3 * i + d]);
      hi[d] = std::max(hi[d], ply.means[3 * i + d]);
    }
  }
  const double extent = std::hypot(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]);
  ASSERT_GT(extent, 0.0);

  std::size_t clamped_scales = 0;
  for (std::size_t i = 0; i < ply.size(); ++i) {
    for (int d = 0; d < 3; ++d) {
      const std::size_t j = 3 * i + d;
      ASSERT_LE(std::fabs(spz.means[j] - ply.means[j]), 1e-3 * extent)
          << "Gaussian " << i << " axis " << d;
      const float spz_scale = spz.log_scales[j];
      if (spz_scale == -10.0f && ply.log_scales[j] < -10.0f) {
        ++clamped_scales;  // below the smallest scale spz can store
      } else {
        ASSERT_NEAR(spz_scale, ply.log_scales[j], 0.04) << "Gaussian " << i << " axis " << d;
      }
      ASSERT_NEAR(spz.sh[j], ply.sh[j], 0.02) << "f_dc of Gaussian " << i;
    }
    ASSERT_NEAR(Sigmoid(spz.opacity_logits[i]), Sigmoid(ply.opacity_logits[i]), 1.0 / 255 + 1e-6)
        << "Gaussian " << i;
    double dot = 0;
    for (int c = 0; c < 4; ++c) dot += spz.rotations[4 * i + c] * ply.rotations[4 * i + c];
    ASSERT_GT(std::fabs(dot), 0.999) << "rotation of Gaussian " << i << " (equal up to sign)";
  }
  EXPECT_LT(clamped_scales, ply.size() / 1000);
}

}  // namespace
}  // namespace ugs
