#include "ugs/formats/gaussians.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

namespace ugs {
namespace {

TEST(GaussianCloudTest, ResizeAllocatesEveryArrayWithZeros) {
  GaussianCloud cloud;
  cloud.sh_degree = 2;
  cloud.resize(5);
  cloud.means[0] = 7.0f;
  cloud.resize(4);  // resize again: old values must not survive
  EXPECT_EQ(cloud.size(), 4u);
  EXPECT_EQ(cloud.means.size(), 12u);
  EXPECT_EQ(cloud.log_scales.size(), 12u);
  EXPECT_EQ(cloud.rotations.size(), 16u);
  EXPECT_EQ(cloud.opacity_logits.size(), 4u);
  EXPECT_EQ(cloud.sh.size(), 4u * 9u * 3u);
  for (float v : cloud.means) EXPECT_EQ(v, 0.0f);
  for (float v : cloud.sh) EXPECT_EQ(v, 0.0f);
}

TEST(GaussianCloudTest, ByteSizeCountsEveryParameter) {
  GaussianCloud cloud;
  cloud.sh_degree = 3;
  cloud.resize(10);
  EXPECT_EQ(cloud.ByteSize(), 10u * (3 + 3 + 4 + 1 + 48) * sizeof(float));
}

TEST(GaussianCloudTest, ValidateAcceptsAConsistentCloud) {
  GaussianCloud cloud;
  cloud.sh_degree = 1;
  cloud.resize(3);
  EXPECT_EQ(cloud.Validate(), "");
  EXPECT_EQ(GaussianCloud().Validate(), "");
}

TEST(GaussianCloudTest, ValidateNamesAWrongSizedArray) {
  GaussianCloud cloud;
  cloud.resize(3);
  cloud.rotations.pop_back();
  const std::string problem = cloud.Validate();
  EXPECT_NE(problem.find("rotations"), std::string::npos) << problem;
  EXPECT_NE(problem.find("11"), std::string::npos) << problem;
}

TEST(GaussianCloudTest, ValidateRejectsAnShDegreeOutsideZeroToThree) {
  GaussianCloud cloud;
  cloud.sh_degree = 4;
  EXPECT_NE(cloud.Validate().find("sh_degree is 4"), std::string::npos);
}

TEST(GaussianCloudTest, ValidateNamesTheFirstNonFiniteValue) {
  GaussianCloud cloud;
  cloud.sh_degree = 1;
  cloud.resize(4);
  cloud.sh[2 * 12 + 5] = std::numeric_limits<float>::quiet_NaN();
  const std::string problem = cloud.Validate();
  EXPECT_NE(problem.find("sh[29]"), std::string::npos) << problem;
  EXPECT_NE(problem.find("Gaussian 2"), std::string::npos) << problem;
  EXPECT_NE(problem.find("nan"), std::string::npos) << problem;

  cloud.sh[29] = 0.0f;
  cloud.log_scales[4] = std::numeric_limits<float>::infinity();
  EXPECT_NE(cloud.Validate().find("log_scales[4] (Gaussian 1) is inf"), std::string::npos)
      << cloud.Validate();
}

}  // namespace
}  // namespace ugs
