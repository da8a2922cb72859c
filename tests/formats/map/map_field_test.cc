// The sparse voxel uncertainty field: what a query near a Gaussian reads,
// what empty space reads, continuity of the trilinear lookup, opacity
// weighting, and that the field loaded from a file is the one built in memory.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>
#include <thread>
#include <vector>

#include "formats/map/map_test_util.h"
#include "ugs/formats/map_file.h"

namespace ugs {
namespace {

using test::Cloud;

Eigen::Vector3d Mean(const UncertaintyMap& map, std::size_t i) {
  return Eigen::Vector3d(Cloud(map).means[3 * i], Cloud(map).means[3 * i + 1], Cloud(map).means[3 * i + 2]);
}

// A 20 x 20 sheet of opaque Gaussians 0.1 apart in z = 0, uncertainty 0.1,
// except one in the middle at 5.0.
UncertaintyMap SheetWithOneUncertainGaussian(std::size_t* uncertain_index) {
  UncertaintyMap map;
  Cloud(map).resize(400);
  for (std::size_t i = 0; i < 400; ++i) {
    Cloud(map).means[3 * i] = 0.1f * static_cast<float>(i % 20);
    Cloud(map).means[3 * i + 1] = 0.1f * static_cast<float>(i / 20);
    Cloud(map).rotations[4 * i] = 1.0f;
    Cloud(map).opacity_logits[i] = 3.0f;
    map.uncertainty.push_back(0.1f);
  }
  *uncertain_index = 10 * 20 + 10;
  map.uncertainty[*uncertain_index] = 5.0f;
  return map;
}

TEST(UncertaintyFieldTest, ReadsHighNearAnUncertainGaussianAndLowElsewhereOnTheSurface) {
  std::size_t uncertain;
  const UncertaintyMap map = SheetWithOneUncertainGaussian(&uncertain);
  const UncertaintyField field = UncertaintyField::Build(map);
  EXPECT_NEAR(field.voxel_size(), 0.2, 1e-6);  // twice the 0.1 spacing
  const float at_uncertain = field.At(Mean(map, uncertain));
  const float at_corner = field.At(Mean(map, 2 * 20 + 2));
  EXPECT_GT(at_uncertain, 0.5f);
  EXPECT_NEAR(at_corner, 0.1f, 1e-5f);
  EXPECT_GT(at_uncertain, 5 * at_corner);
}

TEST(UncertaintyFieldTest, EmptySpaceReadsTheBackgroundTheLargestUncertainty) {
  std::size_t uncertain;
  const UncertaintyMap map = SheetWithOneUncertainGaussian(&uncertain);
  const UncertaintyField field = UncertaintyField::Build(map);
  EXPECT_EQ(field.background(), 5.0f);
  EXPECT_EQ(field.At(Eigen::Vector3d(50, -20, 3)), 5.0f);
  EXPECT_EQ(field.At(Eigen::Vector3d(1, 1, 1)), 5.0f);  // a metre above the sheet
}

TEST(UncertaintyFieldTest, ConstantUncertaintyReadsConstantAtEveryMean) {
  UncertaintyMap map = test::RandomMap(500, 0, 3);
  map.uncertainty.assign(500, 0.25f);
  const UncertaintyField field = UncertaintyField::Build(map);
  for (std::size_t i = 0; i < 500; ++i) ASSERT_NEAR(field.At(Mean(map, i)), 0.25f, 1e-6f) << i;
}

TEST(UncertaintyFieldTest, TrilinearLookupIsContinuous) {
  const UncertaintyMap map = test::RandomMap(2000, 0, 5);
  const UncertaintyField field = UncertaintyField::Build(map);
  const double step = field.voxel_size() / 64;
  // Trilinear: each axis's slope is at most (max - min) / voxel, so along a
  // unit direction a step changes the value by at most sqrt(3) of that.
  const double bound = std::sqrt(3.0) * 1.0 * step / field.voxel_size() + 1e-6;
  const Eigen::Vector3d direction = Eigen::Vector3d(1, 0.6, -0.3).normalized();
  const Eigen::Vector3d start = Mean(map, 17) - 3 * field.voxel_size() * direction;
  float previous = field.At(start);
  double largest_jump = 0;
  for (int s = 1; s <= 6 * 64; ++s) {
    const float value = field.At(start + s * step * direction);
    largest_jump = std::max(largest_jump, static_cast<double>(std::abs(value - previous)));
    previous = value;
  }
  EXPECT_LE(largest_jump, bound);
}

TEST(UncertaintyFieldTest, OpaqueGaussiansOutweighTransparentOnes) {
  UncertaintyMap map;
  Cloud(map).resize(2);
  for (int i = 0; i < 2; ++i) {
    Cloud(map).means[3 * i] = 0.3f;
    Cloud(map).rotations[4 * i] = 1.0f;
  }
  Cloud(map).opacity_logits = {8.0f, -8.0f};
  map.uncertainty = {1.0f, 100.0f};
  map.voxel_size = 1.0;
  const float value = UncertaintyField::Build(map).At(Eigen::Vector3d(0.3, 0, 0));
  EXPECT_GT(value, 1.0f);
  EXPECT_LT(value, 1.1f);  // sigmoid(8) / sigmoid(-8) ~ 3000: the floater weighs 1/3000
}

TEST(UncertaintyFieldTest, LoadedFieldIsTheBuiltOne) {
  test::MapTempDir dir;
  const std::string path = dir.Path("map.vdb");
  const UncertaintyMap map = test::RandomMap(800, 1, 8);
  WriteMapFile(path, map);
  const UncertaintyField built = UncertaintyField::Build(map);
  const UncertaintyField loaded = UncertaintyField::Load(path);
  UncertaintyField with_map;
  ReadMapFile(path, &with_map);
  EXPECT_EQ(loaded.voxel_size(), built.voxel_size());
  EXPECT_EQ(loaded.active_voxels(), built.active_voxels());
  EXPECT_EQ(loaded.background(), built.background());
  EXPECT_EQ(with_map.active_voxels(), built.active_voxels());
  std::vector<Eigen::Vector3d> points;
  for (std::size_t i = 0; i < Cloud(map).size(); ++i) {
    points.push_back(Mean(map, i) + Eigen::Vector3d(0.01, -0.02, 0.005) * static_cast<double>(i % 5));
  }
  const std::vector<float> batch = loaded.At(points);
  for (std::size_t i = 0; i < points.size(); ++i) {
    ASSERT_EQ(loaded.At(points[i]), built.At(points[i])) << i;
    ASSERT_EQ(with_map.At(points[i]), built.At(points[i])) << i;
    ASSERT_EQ(batch[i], built.At(points[i])) << i;
  }
}

TEST(UncertaintyFieldTest, ConcurrentQueriesAgreeWithSerialOnes) {
  const UncertaintyMap map = test::RandomMap(1000, 0, 12);
  const UncertaintyField field = UncertaintyField::Build(map);
  std::vector<float> serial(Cloud(map).size());
  for (std::size_t i = 0; i < serial.size(); ++i) serial[i] = field.At(Mean(map, i));
  std::vector<std::vector<float>> results(4, std::vector<float>(serial.size()));
  std::vector<std::thread> threads;
  for (std::size_t t = 0; t < results.size(); ++t) {
    threads.emplace_back([&, t] {
      for (std::size_t i = 0; i < serial.size(); ++i) results[t][i] = field.At(Mean(map, i));
    });
  }
  for (std::thread& thread : threads) thread.join();
  for (const std::vector<float>& result : results) EXPECT_EQ(result, serial);
}

TEST(UncertaintyFieldTest, NonFiniteAndFarAwayPointsReadTheBackground) {
  const UncertaintyField field = UncertaintyField::Build(test::RandomMap(100, 0, 2));
  const double nan = std::numeric_limits<double>::quiet_NaN();
  for (const Eigen::Vector3d& p : {Eigen::Vector3d(nan, 0, 0), Eigen::Vector3d(0, 1e300, 0),
                                   Eigen::Vector3d(0, 0, -std::numeric_limits<double>::infinity())}) {
    EXPECT_EQ(field.At(p), field.background());
    EXPECT_EQ(field.At(std::vector<Eigen::Vector3d>{p}), std::vector<float>{field.background()});
  }
}

TEST(UncertaintyFieldTest, DefaultFieldReadsZero) {
  const UncertaintyField field;
  EXPECT_EQ(field.At(Eigen::Vector3d(1, 2, 3)), 0.0f);
  EXPECT_EQ(field.voxel_size(), 0.0);
  EXPECT_EQ(field.active_voxels(), 0u);
  EXPECT_TRUE(field.At(std::vector<Eigen::Vector3d>(3, Eigen::Vector3d::Zero())) == std::vector<float>(3, 0.0f));
}

}  // namespace
}  // namespace ugs
