#include "ugs/mapper/image_compare.h"

#include <gtest/gtest.h>

#include <cmath>

namespace ugs {
namespace {

TEST(ImageCompareTest, IdenticalImagesHaveInfinitePsnr) {
  Image a(4, 3, 3);
  for (float& v : a.data) v = 0.25f;
  const ImageComparison c = CompareImages(a, a);
  EXPECT_EQ(c.mse, 0.0);
  EXPECT_TRUE(std::isinf(c.psnr_db));
  EXPECT_NE(DescribeImageComparison(c).find("inf"), std::string::npos);
}

TEST(ImageCompareTest, PsnrOfAKnownError) {
  Image a(10, 10, 3), b(10, 10, 3);
  for (float& v : b.data) v = 0.1f;  // MSE 0.01 -> 20 dB
  const ImageComparison c = CompareImages(a, b);
  EXPECT_NEAR(c.mse, 0.01, 1e-7);
  EXPECT_NEAR(c.psnr_db, 20.0, 1e-4);
  EXPECT_NE(DescribeImageComparison(c).find("PSNR 20.00 dB"), std::string::npos);
}

TEST(ImageCompareTest, ValuesAreClampedLikeAnEightBitFile) {
  Image a(2, 2, 1), b(2, 2, 1);
  for (float& v : a.data) v = 1.7f;
  for (float& v : b.data) v = 1.0f;
  EXPECT_EQ(CompareImages(a, b).mse, 0.0);
}

TEST(ImageCompareTest, SizeMismatchThrows) {
  EXPECT_THROW(CompareImages(Image(4, 4, 3), Image(4, 5, 3)), std::invalid_argument);
  EXPECT_THROW(CompareImages(Image(4, 4, 3), Image(4, 4, 1)), std::invalid_argument);
}

}  // namespace
}  // namespace ugs
