#include "ugs/gradients/fisher.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <string>

#include "render_support/finite_difference.h"
#include "ugs/render/rasterizer.h"
#include "ugs/gradients/rasterizer_backward.h"

namespace ugs {
namespace {

using testing::CentralDifference;
using testing::FdResult;
using testing::FdSample;
using testing::SquareSumsOfColourAndDepth;

PinholeCamera SmallCamera() {
  PinholeCamera camera;
  camera.width = 40;  // 3 x 2 tiles, the last ones partial
  camera.height = 30;
  camera.fx = camera.fy = 36.0;
  camera.cx = 19.2;
  camera.cy = 14.7;
  return camera;
}

// Two views of the scene, from slightly different positions.
std::vector<PosedImage> TwoViews() {
  std::vector<PosedImage> views(2);
  views[0].name = "front";
  views[0].camera = SmallCamera();
  views[1].name = "left";
  views[1].camera = SmallCamera();
  views[1].cam_from_world =
      Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(0.08, Eigen::Vector3d(0.3, 1.0, 0.1).normalized())),
              Eigen::Vector3d(0.12, -0.03, 0.05));
  return views;
}

void AddGaussian(GaussianCloud& cloud, const Eigen::Vector3f& mean, const Eigen::Vector3f& scales,
                 const Eigen::Vector4f& rotation, float opacity, std::mt19937_64& rng) {
  std::normal_distribution<float> normal(0.f, 1.f);
  cloud.means.insert(cloud.means.end(), mean.data(), mean.data() + 3);
  for (int c = 0; c < 3; ++c) cloud.log_scales.push_back(std::log(scales[c]));
  cloud.rotations.insert(cloud.rotations.end(), rotation.data(), rotation.data() + 4);
  cloud.opacity_logits.push_back(std::log(opacity / (1.f - opacity)));
  const int k = cloud.num_sh_coefficients();
  for (int j = 0; j < 3 * k; ++j) cloud.sh.push_back(j < 3 ? 1.2f * normal(rng) : 0.3f * normal(rng));
}

// A few Gaussians of a few pixels, in front of both views: two overlapping,
// one straddling the tile border at x = 16, one nearly transparent, one at
// the image border. SH degree 1, so colour depends on the mean.
GaussianCloud TinyScene() {
  std::mt19937_64 rng(4);
  GaussianCloud cloud;
  cloud.sh_degree = 1;
  AddGaussian(cloud, {0.02f, 0.03f, 2.0f}, {0.16f, 0.09f, 0.12f}, {0.9f, 0.2f, -0.3f, 0.1f}, 0.8f, rng);
  AddGaussian(cloud, {-0.08f, 0.0f, 2.6f}, {0.2f, 0.22f, 0.1f}, {0.5f, -0.5f, 0.4f, 0.3f}, 0.6f, rng);
  AddGaussian(cloud, {-0.17f, -0.2f, 1.8f}, {0.07f, 0.12f, 0.08f}, {1.0f, 0.0f, 0.3f, 0.0f}, 0.9f, rng);
  AddGaussian(cloud, {0.25f, 0.15f, 2.2f}, {0.25f, 0.18f, 0.2f}, {0.3f, 0.8f, 0.1f, -0.2f}, 0.03f, rng);
  AddGaussian(cloud, {0.95f, -0.55f, 2.5f}, {0.12f, 0.15f, 0.1f}, {0.7f, 0.1f, 0.1f, 0.7f}, 0.5f, rng);
  return cloud;
}

// The float parameter behind Fisher column `column` of Gaussian i.
float& Parameter(GaussianCloud& cloud, std::size_t i, int column) {
  if (column < 3) return cloud.means[3 * i + column];
  if (column < 6) return cloud.log_scales[3 * i + column - 3];
  if (column < 10) return cloud.rotations[4 * i + column - 6];
  if (column == 10) return cloud.opacity_logits[i];
  const int k = cloud.num_sh_coefficients();
  if (column < 14) return cloud.sh[i * k * 3 + (column - 11)];
  const int rest = column - 14;  // f_rest_{c (K-1) + k - 1}
  const int c = rest / (k - 1), coefficient = rest % (k - 1) + 1;
  return cloud.sh[(i * k + coefficient) * 3 + c];
}

FisherDiagonal Fisher(const GaussianCloud& cloud, const std::vector<PosedImage>& views, FisherOutput output,
                      int num_threads = 0) {
  FisherOptions options;
  options.output = output;
  options.include_higher_sh = true;
  options.render.num_threads = num_threads;
  return AccumulateFisher(cloud, views, options);
}

// Brute force: J[p, c][k] by central differences of the forward render, for
// every pixel and channel (r, g, b, expected depth) of every view, squared
// and summed. Each pixel is differenced at the largest step where its
// decisions do not change (finite_difference.h: the sum is over all pixels,
// none is dropped), and the sums of squares must agree between step sizes to
// 5e-4; parameters for which no step qualifies are skipped and counted.
//
// Float differences resolve a derivative only down to the renders' rounding;
// an information below 1000 times the estimated noise of its difference
// (a transparent Gaussian's shape, a nearly round Gaussian's rotation) is
// negligible for this test and only checked within that noise. The others
// must match to 1e-3 relative.
TEST(Fisher, MatchesBruteForceFiniteDifferences) {
  GaussianCloud cloud = TinyScene();
  const std::vector<PosedImage> views = TwoViews();
  const FisherDiagonal rgb = Fisher(cloud, views, FisherOutput::kRgb);
  const FisherDiagonal depth = Fisher(cloud, views, FisherOutput::kDepth);
  const FisherDiagonal both = Fisher(cloud, views, FisherOutput::kRgbAndDepth);
  ASSERT_EQ(rgb.params_per_gaussian, 14 + 9);
  RenderOptions options;
  testing::FdOptions fd_options;
  fd_options.max_halvings = 12;
  fd_options.agreement = 5e-4;
  fd_options.unstable_pixels = testing::UnstablePixels::kRefine;
  double largest = 0;
  for (double v : both.values) largest = std::max(largest, v);
  int compared = 0, skipped = 0, negligible = 0;
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    for (int column = 0; column < rgb.params_per_gaussian; ++column) {
      float& value = Parameter(cloud, i, column);
      const float original = value;
      fd_options.step = column < 3 ? 1.0 / 512 : 1.0 / 64;
      double h_rgb = 0, h_depth = 0, noise_rgb = 0, noise_depth = 0;
      bool valid = true;
      for (const PosedImage& view : views) {
        const auto evaluate = [&](double offset) {
          value = static_cast<float>(original + offset);
          const double applied = double{value} - original;
          const RenderResult r = Render(cloud, view.camera, view.cam_from_world, options);
          FdSample sample{{}, testing::DecisionStructure(r, cloud, view.camera, view.cam_from_world, options, {i}),
                          applied};
          for (std::size_t p = 0; p < r.depth.size(); ++p)
            sample.values.insert(sample.values.end(), {r.rgb[3 * p], r.rgb[3 * p + 1], r.rgb[3 * p + 2], r.depth[p]});
          value = original;
          return sample;
        };
        // The sums of squares, colour and depth, are what must agree.
        const FdResult fd = CentralDifference(evaluate, SquareSumsOfColourAndDepth, fd_options);
        if (fd.unchanged) continue;  // no effect in this view
        valid = valid && fd.valid;
        if (fd.checked.empty()) continue;
        h_rgb += fd.checked[0];
        h_depth += fd.checked[1];
        // Independent errors n_j on each difference d_j: sum (d + n)^2 - sum d^2
        // ~ 2 sqrt(sum d^2 n^2) + sum n^2.
        double cross[2] = {0, 0}, square[2] = {0, 0};
        for (std::size_t j = 0; j < fd.derivative.size(); ++j) {
          const double d = fd.derivative[j], n = fd.noise[j];
          cross[j % 4 == 3] += d * d * n * n;
          square[j % 4 == 3] += n * n;
        }
        noise_rgb += 2 * std::sqrt(cross[0]) + square[0];
        noise_depth += 2 * std::sqrt(cross[1]) + square[1];
      }
      const auto check = [&](const FisherDiagonal& fisher, double expected, double noise, const char* output) {
        const double actual = fisher.at(i, column);
        const std::string where = std::string(output) + " Gaussian " + std::to_string(i) + " " +
                                  fisher.parameter_names[column];
        if (!valid) {
          if (actual > 1000 * noise) ++skipped;
          return;
        }
        if (expected <= 1000 * noise) {
          ++negligible;
          EXPECT_NEAR(actual, expected, 10 * noise + 1e-9 * largest) << where;
          return;
        }
        ++compared;
        EXPECT_NEAR(actual, expected, 1e-3 * expected) << where;
      };
      check(rgb, h_rgb, noise_rgb, "rgb");
      check(depth, h_depth, noise_depth, "depth");
      check(both, h_rgb + h_depth, noise_rgb + noise_depth, "rgb+depth");
    }
  }
  EXPECT_GE(compared, 120);
  EXPECT_LE(skipped, 8);
  RecordProperty("compared", compared);
  RecordProperty("negligible", negligible);
  RecordProperty("skipped", skipped);
}

// A larger random scene (near-plane Gaussians with the tx/tz clamp, capped
// alphas, clamped colours), SH degree 2.
GaussianCloud RandomCloud(std::size_t n, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> unit(0.f, 1.f);
  std::normal_distribution<float> normal(0.f, 1.f);
  GaussianCloud cloud;
  cloud.sh_degree = 2;
  for (std::size_t i = 0; i < n; ++i) {
    const float z = unit(rng) < 0.1f ? 0.02f + 0.05f * unit(rng) : 0.6f + 3.f * unit(rng);
    const Eigen::Vector3f mean((unit(rng) * 1.4f - 0.7f) * z * 0.6f, (unit(rng) * 1.4f - 0.7f) * z * 0.45f, z);
    const Eigen::Vector3f scales(0.01f + 0.1f * unit(rng), 0.01f + 0.1f * unit(rng), 0.01f + 0.1f * unit(rng));
    const Eigen::Vector4f rotation(normal(rng), normal(rng), normal(rng), normal(rng));
    AddGaussian(cloud, mean, scales, rotation, 0.005f + 0.994f * unit(rng), rng);
  }
  return cloud;
}

// The outer-product trick is exact: diag(G^T M G) with M = sum_p g_p g_p^T
// equals squaring each pixel's full gradient. The naive path: one backward
// pass per pixel and channel (upstream gradient 1 there, 0 elsewhere), its
// raw-parameter gradient squared and summed.
TEST(Fisher, OuterProductTrickEqualsPerPixelSquaring) {
  const GaussianCloud cloud = RandomCloud(40, 9);
  const std::vector<PosedImage> views = TwoViews();
  const FisherDiagonal rgb = Fisher(cloud, views, FisherOutput::kRgb);
  const FisherDiagonal depth = Fisher(cloud, views, FisherOutput::kDepth);
  const FisherDiagonal both = Fisher(cloud, views, FisherOutput::kRgbAndDepth);
  const int p_count = rgb.params_per_gaussian;
  std::vector<double> naive_rgb(cloud.size() * p_count, 0.0), naive_depth(naive_rgb.size(), 0.0);
  GaussianCloud probe = cloud;  // for Parameter()'s index arithmetic on the gradient arrays
  for (const PosedImage& view : views) {
    const std::size_t pixels = static_cast<std::size_t>(view.camera.width) * view.camera.height;
    std::vector<float> d_rgb(3 * pixels, 0.f), d_depth(pixels, 0.f);
    const auto accumulate = [&](const RenderOutputGradients& upstream, std::vector<double>& naive) {
      const RenderBackwardResult g = RenderBackward(cloud, view.camera, view.cam_from_world, {}, upstream);
      probe.means = g.gaussians.means;
      probe.log_scales = g.gaussians.log_scales;
      probe.rotations = g.gaussians.rotations;
      probe.opacity_logits = g.gaussians.opacity_logits;
      probe.sh = g.gaussians.sh;
      for (std::size_t i = 0; i < cloud.size(); ++i)
        for (int k = 0; k < p_count; ++k) {
          const double d = Parameter(probe, i, k);
          naive[i * p_count + k] += d * d;
        }
    };
    for (std::size_t j = 0; j < 3 * pixels; ++j) {
      d_rgb[j] = 1.f;
      accumulate({d_rgb, {}, {}}, naive_rgb);
      d_rgb[j] = 0.f;
    }
    for (std::size_t p = 0; p < pixels; ++p) {
      d_depth[p] = 1.f;
      accumulate({{}, {}, d_depth}, naive_depth);
      d_depth[p] = 0.f;
    }
  }
  double largest = 0;
  for (double v : both.values) largest = std::max(largest, v);
  int nonzero = 0;
  for (std::size_t j = 0; j < naive_rgb.size(); ++j) {
    ASSERT_NEAR(rgb.values[j], naive_rgb[j], 1e-5 * naive_rgb[j] + 1e-9 * largest)
        << rgb.parameter_names[j % p_count] << " of " << j / p_count;
    ASSERT_NEAR(depth.values[j], naive_depth[j], 1e-5 * naive_depth[j] + 1e-9 * largest)
        << depth.parameter_names[j % p_count] << " of " << j / p_count;
    ASSERT_NEAR(both.values[j], naive_rgb[j] + naive_depth[j], 1e-5 * (naive_rgb[j] + naive_depth[j]) + 1e-9 * largest);
    nonzero += naive_rgb[j] > 0;
  }
  EXPECT_GT(nonzero, 200);
}

TEST(Fisher, IdenticalBytesForOneAndTwoThreads) {
  const GaussianCloud cloud = RandomCloud(5000, 3);
  std::vector<PosedImage> views = TwoViews();
  for (PosedImage& view : views) view.camera = view.camera.Scaled(160);
  const FisherDiagonal one = Fisher(cloud, views, FisherOutput::kRgbAndDepth, 1);
  const FisherDiagonal two = Fisher(cloud, views, FisherOutput::kRgbAndDepth, 2);
  ASSERT_EQ(one.values.size(), two.values.size());
  EXPECT_EQ(std::memcmp(one.values.data(), two.values.data(), one.values.size() * sizeof(double)), 0);
}

TEST(Fisher, ParameterNamesAndCsvContract) {
  EXPECT_EQ(FisherParameterNames(3, false).size(), 14u);
  const std::vector<std::string> with_rest = FisherParameterNames(1, true);
  ASSERT_EQ(with_rest.size(), 23u);
  EXPECT_EQ(with_rest[14], "f_rest_0");
  EXPECT_EQ(with_rest[22], "f_rest_8");

  const GaussianCloud cloud = TinyScene();
  const std::vector<PosedImage> views = TwoViews();
  int calls = 0;
  const FisherDiagonal fisher = AccumulateFisher(cloud, views, {}, [&](int done, int total) {
    EXPECT_EQ(done, ++calls);
    EXPECT_EQ(total, 2);
  });
  EXPECT_EQ(calls, 2);
  EXPECT_EQ(fisher.num_views, 2);
  const std::string path = (std::filesystem::temp_directory_path() / "ugs_fisher_test.csv").string();
  WriteFisherCsv(path, fisher);
  std::ifstream in(path);
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line,
            "index,mean_x,mean_y,mean_z,log_scale_0,log_scale_1,log_scale_2,rot_w,rot_x,rot_y,rot_z,opacity_logit,"
            "f_dc_0,f_dc_1,f_dc_2");
  std::size_t rows = 0;
  while (std::getline(in, line)) {
    std::stringstream fields(line);
    std::string field;
    std::getline(fields, field, ',');
    EXPECT_EQ(field, std::to_string(rows));
    for (int k = 0; k < 14; ++k) {
      ASSERT_TRUE(std::getline(fields, field, ','));
      char expected[32];
      std::snprintf(expected, sizeof expected, "%.9g", fisher.at(rows, k));
      EXPECT_EQ(field, expected);
    }
    ++rows;
  }
  EXPECT_EQ(rows, cloud.size());
  std::filesystem::remove(path);
}

TEST(Fisher, RejectsInvalidInput) {
  const GaussianCloud cloud = TinyScene();
  std::vector<PosedImage> views = TwoViews();
  FisherOptions options;
  options.render.background[1] = 0.5f;
  EXPECT_NE(options.Validate().find("background"), std::string::npos);
  EXPECT_THROW(AccumulateFisher(cloud, views, options), std::invalid_argument);
  options = {};
  options.render.near_plane = 0;
  EXPECT_NE(options.Validate().find("near_plane"), std::string::npos);
  views[1].camera.fx = -1;
  try {
    AccumulateFisher(cloud, views, {});
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("view 1 (left)"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace ugs
