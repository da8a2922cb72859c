#include "ugs/gradients/photometric_loss.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

namespace ugs {
namespace {

struct Images {
  int width, height;
  std::vector<float> rendered, target, mask;
};

Images RandomImages(int width, int height, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> u(0.f, 1.f);
  Images im{width, height, {}, {}, {}};
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      for (int c = 0; c < 3; ++c) {
        const float base = 0.5f + 0.3f * std::sin(0.4f * x + 0.3f * y + c);
        im.target.push_back(base);
        im.rendered.push_back(std::clamp(base + 0.2f * (u(rng) - 0.5f), 0.f, 1.f));
      }
      im.mask.push_back(x < width / 3 ? 0.f : 1.f);
    }
  return im;
}

// SSIM written directly in 2D from the reference's definition (zero padding,
// 11 x 11 Gaussian window of sigma 1.5, C1 = 0.01^2, C2 = 0.03^2), in double.
double ReferenceSsim(const std::vector<float>& a, const std::vector<float>& b, int w, int h) {
  double g[11], sum = 0;
  for (int i = 0; i < 11; ++i) sum += g[i] = std::exp(-(i - 5) * (i - 5) / (2 * 1.5 * 1.5));
  for (double& v : g) v /= sum;
  double total = 0;
  for (int c = 0; c < 3; ++c)
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        double mx = 0, my = 0, xx = 0, yy = 0, xy = 0;
        for (int dy = -5; dy <= 5; ++dy)
          for (int dx = -5; dx <= 5; ++dx) {
            const int u = x + dx, v = y + dy;
            if (u < 0 || v < 0 || u >= w || v >= h) continue;
            const double k = g[dx + 5] * g[dy + 5];
            const double p = a[3 * (v * w + u) + c], q = b[3 * (v * w + u) + c];
            mx += k * p, my += k * q, xx += k * p * p, yy += k * q * q, xy += k * p * q;
          }
        const double sxx = xx - mx * mx, syy = yy - my * my, sxy = xy - mx * my;
        const double c1 = 1e-4, c2 = 9e-4;
        total += (2 * mx * my + c1) * (2 * sxy + c2) / ((mx * mx + my * my + c1) * (sxx + syy + c2));
      }
  return total / (3.0 * w * h);
}

TEST(PhotometricLoss, SsimMatchesADirectTwoDimensionalReference) {
  const Images im = RandomImages(37, 23, 1);
  EXPECT_NEAR(MeanSsimRgb(im.rendered, im.target, im.width, im.height),
              ReferenceSsim(im.rendered, im.target, im.width, im.height), 2e-6);
  EXPECT_NEAR(MeanSsimRgb(im.target, im.target, im.width, im.height), 1.0, 1e-6);
}

TEST(PhotometricLoss, ValueIsTheWeightedSumOfL1AndDssim) {
  const Images im = RandomImages(30, 20, 2);
  PhotometricLoss loss;
  const PhotometricLossValue v = loss.Evaluate(im.rendered, im.target, {}, im.width, im.height, {}, nullptr);
  double l1 = 0;
  for (std::size_t e = 0; e < im.rendered.size(); ++e) l1 += std::abs(double(im.rendered[e]) - im.target[e]);
  l1 /= im.rendered.size();
  EXPECT_NEAR(v.l1, l1, 1e-7);
  EXPECT_NEAR(v.total, 0.8 * l1 + 0.2 * (1 - ReferenceSsim(im.rendered, im.target, im.width, im.height)), 1e-6);
}

// Central differences of the loss in double-checked float: every pixel of a
// small image, with and without a mask.
void CheckGradient(bool masked) {
  const Images im = RandomImages(19, 14, masked ? 4 : 3);
  const std::vector<float> mask = masked ? im.mask : std::vector<float>{};
  PhotometricLoss loss;
  std::vector<float> grad;
  loss.Evaluate(im.rendered, im.target, mask, im.width, im.height, {}, &grad);
  std::vector<float> x = im.rendered;
  const float h = 1e-3f;
  int checked = 0;
  for (std::size_t e = 0; e < x.size(); ++e) {
    const float diff = im.rendered[e] - im.target[e];
    if (std::abs(diff) < 2 * h) continue;  // |.| is not differentiable at 0
    x[e] = im.rendered[e] + h;
    const double up = loss.Evaluate(x, im.target, mask, im.width, im.height, {}, nullptr).total;
    x[e] = im.rendered[e] - h;
    const double down = loss.Evaluate(x, im.target, mask, im.width, im.height, {}, nullptr).total;
    x[e] = im.rendered[e];
    const double fd = (up - down) / (2 * h);
    ASSERT_NEAR(grad[e], fd, 0.02 * std::abs(fd) + 2e-7) << "element " << e;
    if (masked && im.mask[e / 3] == 0) ASSERT_EQ(grad[e], 0.f);
    ++checked;
  }
  EXPECT_GT(checked, 600);
}

TEST(PhotometricLoss, GradientMatchesFiniteDifferences) { CheckGradient(false); }
TEST(PhotometricLoss, MaskedGradientMatchesFiniteDifferences) { CheckGradient(true); }

TEST(PhotometricLoss, RejectsMismatchedSizesAndOptions) {
  const Images im = RandomImages(10, 8, 5);
  PhotometricLoss loss;
  std::vector<float> short_image(10, 0.f);
  EXPECT_THROW(loss.Evaluate(short_image, im.target, {}, 10, 8, {}, nullptr), std::invalid_argument);
  EXPECT_THROW(loss.Evaluate(im.rendered, im.target, short_image, 10, 8, {}, nullptr), std::invalid_argument);
  PhotometricLossOptions bad;
  bad.lambda_dssim = 1.5;
  EXPECT_THROW(loss.Evaluate(im.rendered, im.target, {}, 10, 8, bad, nullptr), std::invalid_argument);
}

}  // namespace
}  // namespace ugs
