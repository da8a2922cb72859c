// The Scaffold-GS Fisher diagonal (ugs/gradients/scaffold_fisher.h):
// against brute-force finite differences of decode + render for every
// offset coordinate and feature entry of small random models, the offsets
// exactly against the explicit Fisher of the decoded clouds, the cross terms
// between an anchor's Gaussians (absent from the per-Gaussian
// approximation), determinism, validation and the CSV files.
#include "render_support/scaffold_models.h"
#include "ugs/gradients/scaffold_fisher.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <initializer_list>
#include <iostream>
#include <random>
#include <sstream>
#include <string>
#include <utility>

#include "render_support/finite_difference.h"
#include "ugs/gradients/fisher.h"
#include "ugs/gradients/projection_jacobian.h"
#include "ugs/render/internal/scaffold_decode.h"
#include "ugs/render/internal/tile_lists.h"
#include "ugs/render/rasterizer.h"
#include "ugs/render/scaffold_decoder.h"

namespace ugs {
namespace {

using testing::CentralDifference;
using testing::FdResult;
using testing::FdSample;
using testing::SquareSumsOfColourAndDepth;

// Scaffold-GS's prefilter and rasterizer near plane, for both.
constexpr double kNearPlane = 0.2;

struct Flavour {
  bool feature_bank = false;
  bool dist = false;  // all three add_*_dist flags
  int n_offsets = 4;
  int feat_dim = 8;
};

PinholeCamera SmallCamera(int width = 32, int height = 24) {
  PinholeCamera camera;
  camera.width = width;  // 2 x 2 tiles at 32 x 24, the lower ones partial
  camera.height = height;
  camera.fx = camera.fy = 30.0 * width / 32.0;
  camera.cx = 0.49 * width;
  camera.cy = 0.485 * height;
  return camera;
}

// Two views of the model, the second slightly turned and moved.
std::vector<PosedImage> TwoViews(int width = 32, int height = 24) {
  std::vector<PosedImage> views(2);
  views[0].name = "front";
  views[1].name = "left";
  for (PosedImage& view : views) view.camera = SmallCamera(width, height);
  views[1].cam_from_world =
      Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(0.07, Eigen::Vector3d(0.3, 1.0, 0.1).normalized())),
              Eigen::Vector3d(0.1, -0.03, 0.05));
  return views;
}

// Anchors 2 to 2.8 in front of the camera within the image, their neural
// Gaussians spread over a few pixels by offsets of ~0.1 (so an anchor's
// Gaussians overlap each other and the neighbours'), a few pixels wide; the
// MLPs PyTorch-initialised, the opacity biases raised so that ~3/4 are kept.
ScaffoldGsModel RandomModel(const Flavour& flavour, std::size_t num_anchors, uint64_t seed, double spread = 0.55) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::normal_distribution<double> normal(0.0, 1.0);
  ScaffoldGsModel model;
  ScaffoldGsConfig& c = model.config;
  c.feat_dim = flavour.feat_dim;
  c.n_offsets = flavour.n_offsets;
  c.use_feat_bank = flavour.feature_bank;
  c.add_opacity_dist = c.add_cov_dist = c.add_color_dist = flavour.dist;
  const std::size_t k = c.n_offsets, f = c.feat_dim;
  for (std::size_t a = 0; a < num_anchors; ++a) {
    const double z = 2.0 + 0.8 * unit(rng);
    const double x = (2 * unit(rng) - 1) * spread * 0.5 * z, y = (2 * unit(rng) - 1) * spread * 0.37 * z;
    model.anchors.insert(model.anchors.end(), {float(x), float(y), float(z)});
    const float offset_scale = static_cast<float>(std::log(0.08 + 0.04 * unit(rng)));
    const float base = static_cast<float>(std::log(0.22 + 0.1 * unit(rng)));
    model.scalings.insert(model.scalings.end(), {offset_scale, offset_scale, offset_scale, base, base, base});
    model.rotations.insert(model.rotations.end(), {1.f, 0.f, 0.f, 0.f});
    model.opacity_logits.push_back(-2.197f);
    for (std::size_t i = 0; i < 3 * k; ++i) model.offsets.push_back(static_cast<float>(normal(rng)));
    for (std::size_t i = 0; i < f; ++i) model.features.push_back(static_cast<float>(normal(rng)));
  }
  test::RandomTwoLayerMlp(rng, c.opacity_input_dim(), c.feat_dim, c.n_offsets, &model.opacity_mlp);
  test::RandomTwoLayerMlp(rng, c.cov_input_dim(), c.feat_dim, 7 * c.n_offsets, &model.cov_mlp);
  test::RandomTwoLayerMlp(rng, c.color_input_dim(), c.feat_dim, 3 * c.n_offsets, &model.color_mlp);
  if (c.use_feat_bank) test::RandomTwoLayerMlp(rng, 4, c.feat_dim, 3, &model.feature_bank_mlp);
  for (float& b : model.opacity_mlp.output.bias) b += 0.35f;
  EXPECT_EQ(model.Validate(), "");
  return model;
}

ScaffoldFisherOptions Options(FisherOutput output, int num_threads = 0, bool drop_cross_terms = false) {
  ScaffoldFisherOptions options;
  options.output = output;
  options.render.near_plane = kNearPlane;
  options.render.num_threads = num_threads;
  options.decode.near_plane = kNearPlane;
  options.drop_feature_cross_terms = drop_cross_terms;
  return options;
}

// A hash of the decode's discrete decisions: visible anchors, kept neural
// Gaussians and the ReLU pattern of every hidden unit. Added to every
// pixel's structure, so that a step that flips one is unstable everywhere.
uint32_t DecodeDecisions(const render_internal::ScaffoldViewActivations& act) {
  uint32_t hash = 2166136261u;
  const auto mix = [&](uint32_t v) { hash = (hash ^ v) * 16777619u; };
  for (uint32_t v : act.visible) mix(v);
  for (uint32_t s : act.kept_slots) mix(s);
  for (float h : act.hidden_pre) mix(h > 0.0f);
  for (float h : act.bank_hidden_pre) mix(h > 0.0f);
  return hash;
}

// A hash of the renderer's depth order of the decoded Gaussians: a swap is
// a jump in the pixels both cover (DecisionStructure does not see it).
uint32_t DepthOrder(const GaussianCloud& cloud, const PosedImage& view, const RenderOptions& options) {
  render_internal::ViewLists lists;
  render_internal::BuildViewLists(cloud, view.camera, view.cam_from_world, options, false, &lists);
  uint32_t hash = 2166136261u;
  for (uint32_t i : lists.sorted.source_index) hash = (hash ^ i) * 16777619u;
  return hash;
}

// Decode + render of one view: rgb and expected depth per pixel, and the
// decisions (the renderer's per pixel, the decoder's and the depth order for
// all).
FdSample Evaluate(const ScaffoldGsModel& model, const PosedImage& view, double applied) {
  static render_internal::ScaffoldDecodeWorkspace workspace;
  render_internal::ScaffoldViewActivations act;
  GaussianCloud cloud;
  ScaffoldDecodeOptions decode;
  decode.near_plane = kNearPlane;
  render_internal::DecodeScaffoldView(model, view.camera, view.cam_from_world, decode, &workspace, &act, &cloud,
                                      nullptr);
  RenderOptions options;
  options.near_plane = kNearPlane;
  const RenderResult r = Render(cloud, view.camera, view.cam_from_world, options);
  FdSample sample{{}, testing::DecisionStructure(r, cloud, view.camera, view.cam_from_world, options), applied};
  const uint32_t decisions = DecodeDecisions(act) + 977u * DepthOrder(cloud, view, options);
  for (uint32_t& s : sample.structure) s += decisions;
  for (std::size_t p = 0; p < r.depth.size(); ++p)
    sample.values.insert(sample.values.end(), {r.rgb[3 * p], r.rgb[3 * p + 1], r.rgb[3 * p + 2], r.depth[p]});
  return sample;
}

// Brute force for one parameter: per view, every pixel's and channel's
// derivative by central differences (each pixel at the largest step where
// its decisions hold), squared and summed, colour and depth apart, with the
// differences' estimated noise (fisher_test.cc).
struct BruteForce {
  bool valid = true;
  double h[2] = {0, 0};      // rgb, depth
  double noise[2] = {0, 0};
};

BruteForce Differentiate(ScaffoldGsModel& model, float* value, const std::vector<PosedImage>& views, double step) {
  testing::FdOptions fd_options;
  fd_options.max_halvings = 12;
  fd_options.agreement = 5e-4;
  fd_options.unstable_pixels = testing::UnstablePixels::kRefine;
  fd_options.step = step;
  const float original = *value;
  BruteForce out;
  for (const PosedImage& view : views) {
    const auto evaluate = [&](double offset) {
      *value = static_cast<float>(original + offset);
      FdSample sample = Evaluate(model, view, double{*value} - original);
      *value = original;
      return sample;
    };
    // The sums of squares, colour and depth, are what must agree.
    const FdResult fd = CentralDifference(evaluate, SquareSumsOfColourAndDepth, fd_options);
    if (fd.unchanged) continue;  // no effect in this view
    out.valid = out.valid && fd.valid;
    if (fd.checked.empty()) continue;
    double cross[2] = {0, 0}, square[2] = {0, 0};
    for (std::size_t j = 0; j < fd.derivative.size(); ++j) {
      const double d = fd.derivative[j], n = fd.noise[j];
      cross[j % 4 == 3] += d * d * n * n;
      square[j % 4 == 3] += n * n;
    }
    for (int o = 0; o < 2; ++o) {
      out.h[o] += fd.checked[o];
      out.noise[o] += 2 * std::sqrt(cross[o]) + square[o];
    }
  }
  return out;
}

// Tallies of one parameter kind's checks.
struct Tally {
  int compared = 0, negligible = 0, skipped = 0;
  std::vector<double> errors;  // relative, of the compared
  double largest_error() const { return errors.empty() ? 0.0 : *std::max_element(errors.begin(), errors.end()); }
  double median_error() const {
    std::vector<double> e = errors;
    std::nth_element(e.begin(), e.begin() + e.size() / 2, e.end());
    return e.empty() ? 0.0 : e[e.size() / 2];
  }
};

struct Exact {
  ScaffoldFisherDiagonal rgb, depth, both;
};

Exact ExactFisher(const ScaffoldGsModel& model, const std::vector<PosedImage>& views) {
  return {AccumulateScaffoldFisher(model, views, Options(FisherOutput::kRgb)),
          AccumulateScaffoldFisher(model, views, Options(FisherOutput::kDepth)),
          AccumulateScaffoldFisher(model, views, Options(FisherOutput::kRgbAndDepth))};
}

// Compares the three outputs' values at `index` with the brute force: to
// 1e-3 relative where resolved (above 1000 times its noise), else within it.
void Check(const Exact& exact, const std::vector<double> ScaffoldFisherDiagonal::*values, std::size_t index,
           const BruteForce& fd, double largest, const std::string& where, Tally& tally) {
  const struct {
    const ScaffoldFisherDiagonal* fisher;
    double expected, noise;
    const char* name;
  } outputs[3] = {{&exact.rgb, fd.h[0], fd.noise[0], "rgb"},
                  {&exact.depth, fd.h[1], fd.noise[1], "depth"},
                  {&exact.both, fd.h[0] + fd.h[1], fd.noise[0] + fd.noise[1], "rgb+depth"}};
  for (const auto& o : outputs) {
    const double actual = (o.fisher->*values)[index];
    if (!fd.valid) {
      if (actual > 1000 * o.noise) ++tally.skipped;
      continue;
    }
    if (o.expected <= 1000 * o.noise) {
      ++tally.negligible;
      EXPECT_NEAR(actual, o.expected, 10 * o.noise + 1e-9 * largest) << o.name << " " << where;
      continue;
    }
    ++tally.compared;
    tally.errors.push_back(std::abs(actual - o.expected) / o.expected);
    EXPECT_NEAR(actual, o.expected, 1e-3 * o.expected) << o.name << " " << where;
  }
}

// Every offset coordinate and every feature_stride-th feature entry of
// 4-anchor models (one per seed), for the three outputs.
void ExpectMatchesBruteForce(const Flavour& flavour, std::initializer_list<uint64_t> seeds, const char* name,
                             int feature_stride = 1) {
  const std::vector<PosedImage> views = TwoViews();
  const std::size_t k = flavour.n_offsets, f = flavour.feat_dim;
  Tally offsets, features;
  for (uint64_t seed : seeds) {
    ScaffoldGsModel model = RandomModel(flavour, 4, seed);
    const Exact exact = ExactFisher(model, views);
    ASSERT_GT(exact.rgb.mean_kept_fraction, 0.5);
    double largest = 0;
    for (double v : exact.both.offsets) largest = std::max(largest, v);
    for (double v : exact.both.features) largest = std::max(largest, v);
    const std::string where = "seed " + std::to_string(seed) + " ";
    for (std::size_t e = 0; e < model.num_neural_gaussians(); ++e)
      for (int c = 0; c < 3; ++c) {
        const BruteForce fd = Differentiate(model, &model.offsets[e * 3 + c], views, 1.0 / 8);
        Check(exact, &ScaffoldFisherDiagonal::offsets, e * 3 + c, fd, largest,
              where + "offset " + std::to_string(e / k) + "." + std::to_string(e % k) + "." + std::to_string(c),
              offsets);
      }
    for (std::size_t a = 0; a < model.num_anchors(); ++a)
      for (std::size_t i = 0; i < f; i += feature_stride) {
        const BruteForce fd = Differentiate(model, &model.features[a * f + i], views, 1.0 / 4);
        Check(exact, &ScaffoldFisherDiagonal::features, a * f + i, fd, largest,
              where + "feature " + std::to_string(a) + "." + std::to_string(i), features);
      }
  }
  for (const auto& [kind, t] : {std::pair<const char*, const Tally&>{"offsets", offsets}, {"features", features}})
    std::cout << name << ", " << kind << ": " << t.compared << " compared (relative error median "
              << t.median_error() << ", largest " << t.largest_error() << "), " << t.negligible
              << " within noise, " << t.skipped << " without a step where the differences agree\n";
  ::testing::Test::RecordProperty("offsets_compared", offsets.compared);
  ::testing::Test::RecordProperty("features_compared", features.compared);
  // A quarter of the offsets are not kept (no information: within noise);
  // the depth channel's differences are the noisiest.
  const int offset_checks = offsets.compared + offsets.negligible + offsets.skipped;
  const int feature_checks = features.compared + features.negligible + features.skipped;
  EXPECT_GE(offsets.compared, offset_checks / 2);
  EXPECT_GE(features.compared, feature_checks / 4);
  EXPECT_LE(offsets.skipped + features.skipped, (offset_checks + feature_checks) / 20);
}

TEST(ScaffoldFisher, MatchesBruteForceFiniteDifferences) {
  ExpectMatchesBruteForce(Flavour{}, {11, 2, 6}, "plain");
}

TEST(ScaffoldFisher, MatchesBruteForceWithFeatureBankAndDistances) {
  Flavour flavour;
  flavour.feature_bank = true;
  flavour.dist = true;
  ExpectMatchesBruteForce(flavour, {23, 3, 4}, "feature bank + dist");
}

// The reference's F = 32 (its arithmetic specialised), k = 3, with the bank.
TEST(ScaffoldFisher, MatchesBruteForceAtTheDefaultFeatureWidth) {
  Flavour flavour;
  flavour.feature_bank = true;
  flavour.n_offsets = 3;
  flavour.feat_dim = 32;
  ExpectMatchesBruteForce(flavour, {5, 6}, "F = 32", 3);
}

// The offsets are exp(s)^2 times the explicit Fisher of the decoded means:
// AccumulateFisher's outer-product path, independent of the per-pixel pass.
TEST(ScaffoldFisher, OffsetsEqualScaledExplicitMeanFisher) {
  Flavour flavour;
  flavour.n_offsets = 5;
  ScaffoldGsModel model = RandomModel(flavour, 30, 5, 0.9);
  for (float& b : model.opacity_mlp.output.bias) b += 1.5f;  // some alphas at the 0.99 cap
  const std::vector<PosedImage> views = TwoViews(64, 48);
  for (FisherOutput output : {FisherOutput::kRgb, FisherOutput::kDepth, FisherOutput::kRgbAndDepth}) {
    const ScaffoldFisherDiagonal fisher = AccumulateScaffoldFisher(model, views, Options(output));
    std::vector<double> expected(fisher.offsets.size(), 0.0);
    ScaffoldDecoder decoder;
    for (const PosedImage& view : views) {
      GaussianCloud cloud;
      std::vector<uint32_t> elements;
      decoder.Decode(model, view.camera, view.cam_from_world, Options(output).decode, &cloud, &elements);
      FisherOptions explicit_options;
      explicit_options.output = output;
      explicit_options.render = Options(output).render;
      const FisherDiagonal h = AccumulateFisher(cloud, {view}, explicit_options);
      for (std::size_t i = 0; i < cloud.size(); ++i)
        for (int c = 0; c < 3; ++c) {
          const double scale = std::exp(double(model.scalings[6 * (elements[i] / flavour.n_offsets) + c]));
          expected[elements[i] * 3 + c] += scale * scale * h.at(i, kParamMeanX + c);
        }
    }
    double largest = *std::max_element(expected.begin(), expected.end());
    ASSERT_GT(largest, 0.0);
    int nonzero = 0;
    for (std::size_t j = 0; j < expected.size(); ++j) {
      ASSERT_NEAR(fisher.offsets[j], expected[j], 1e-5 * expected[j] + 1e-9 * largest) << "offset value " << j;
      nonzero += expected[j] > 0;
    }
    EXPECT_GT(nonzero, 150);
  }
}

// Dropping the cross terms between an anchor's Gaussians in a pixel (the
// per-Gaussian approximation) changes the features' information where an
// anchor's Gaussians overlap (the first brute-force model, whose exact
// values the differences confirm), and nothing when an anchor has one
// Gaussian.
TEST(ScaffoldFisher, CrossTermsBetweenAnAnchorsGaussians) {
  ScaffoldGsModel model = RandomModel(Flavour{}, 4, 11);
  const std::vector<PosedImage> views = TwoViews();
  const ScaffoldFisherDiagonal exact = AccumulateScaffoldFisher(model, views, Options(FisherOutput::kRgb));
  const ScaffoldFisherDiagonal approx = AccumulateScaffoldFisher(model, views, Options(FisherOutput::kRgb, 0, true));
  EXPECT_EQ(exact.offsets, approx.offsets);
  double largest_difference = 0;
  for (std::size_t j = 0; j < exact.features.size(); ++j)
    if (exact.features[j] > 0)
      largest_difference = std::max(largest_difference, std::abs(approx.features[j] / exact.features[j] - 1));
  std::cout << "largest relative change of a feature's information without the cross terms: " << largest_difference
            << "\n";
  EXPECT_GT(largest_difference, 0.1);

  Flavour single;
  single.n_offsets = 1;
  const ScaffoldGsModel lone = RandomModel(single, 12, 3, 0.8);
  const ScaffoldFisherDiagonal lone_exact = AccumulateScaffoldFisher(lone, views, Options(FisherOutput::kRgbAndDepth));
  const ScaffoldFisherDiagonal lone_approx =
      AccumulateScaffoldFisher(lone, views, Options(FisherOutput::kRgbAndDepth, 0, true));
  EXPECT_EQ(lone_exact.features, lone_approx.features);
  EXPECT_GT(*std::max_element(lone_exact.features.begin(), lone_exact.features.end()), 0.0);
}

TEST(ScaffoldFisher, IdenticalBytesForOneAndTwoThreads) {
  Flavour flavour;
  flavour.feature_bank = true;
  flavour.n_offsets = 5;
  const ScaffoldGsModel model = RandomModel(flavour, 600, 8, 1.1);
  const std::vector<PosedImage> views = TwoViews(160, 120);
  const ScaffoldFisherDiagonal one = AccumulateScaffoldFisher(model, views, Options(FisherOutput::kRgbAndDepth, 1));
  const ScaffoldFisherDiagonal two = AccumulateScaffoldFisher(model, views, Options(FisherOutput::kRgbAndDepth, 2));
  ASSERT_EQ(one.offsets.size(), two.offsets.size());
  ASSERT_EQ(one.features.size(), two.features.size());
  EXPECT_EQ(std::memcmp(one.offsets.data(), two.offsets.data(), one.offsets.size() * sizeof(double)), 0);
  EXPECT_EQ(std::memcmp(one.features.data(), two.features.data(), one.features.size() * sizeof(double)), 0);
  EXPECT_GT(*std::max_element(one.features.begin(), one.features.end()), 0.0);
}

// The kept fraction per view, averaged; a view that sees no anchor (the
// third, turned away) decodes nothing, adds nothing and counts 0.
TEST(ScaffoldFisher, KeptFractionAndProgress) {
  const ScaffoldGsModel model = RandomModel(Flavour{}, 10, 4, 0.8);
  std::vector<PosedImage> views = TwoViews();
  views.push_back(views[0]);
  views[2].name = "away";
  views[2].cam_from_world = Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(3.1, Eigen::Vector3d::UnitY())),
                                    Eigen::Vector3d::Zero());
  double expected = 0;
  ScaffoldDecoder decoder;
  for (const PosedImage& view : views) {
    GaussianCloud cloud;
    ScaffoldDecodeSummary summary;
    decoder.Decode(model, view.camera, view.cam_from_world, Options(FisherOutput::kRgb).decode, &cloud, nullptr,
                   &summary);
    if (summary.num_visible_anchors > 0)
      expected += double(summary.num_kept) / (summary.num_visible_anchors * model.config.n_offsets) / views.size();
    else
      EXPECT_EQ(view.name, "away");
  }
  int calls = 0;
  const ScaffoldFisherDiagonal fisher =
      AccumulateScaffoldFisher(model, views, Options(FisherOutput::kRgb), [&](int done, int total) {
        EXPECT_EQ(done, ++calls);
        EXPECT_EQ(total, 3);
      });
  EXPECT_EQ(calls, 3);
  EXPECT_EQ(fisher.num_views, 3);
  const ScaffoldFisherDiagonal two = AccumulateScaffoldFisher(model, TwoViews(), Options(FisherOutput::kRgb));
  EXPECT_EQ(fisher.features, two.features);
  EXPECT_EQ(fisher.offsets, two.offsets);
  const ScaffoldFisherDiagonal none = AccumulateScaffoldFisher(model, {}, Options(FisherOutput::kRgb));
  EXPECT_EQ(none.num_views, 0);
  EXPECT_EQ(none.mean_kept_fraction, 0.0);
  EXPECT_EQ(none.features, std::vector<double>(model.num_anchors() * 8, 0.0));
  EXPECT_EQ(fisher.num_anchors, 10u);
  EXPECT_EQ(fisher.n_offsets, 4);
  EXPECT_EQ(fisher.feat_dim, 8);
  EXPECT_DOUBLE_EQ(fisher.mean_kept_fraction, expected);
}

TEST(ScaffoldFisher, RejectsInvalidInput) {
  const ScaffoldGsModel model = RandomModel(Flavour{}, 4, 11);
  std::vector<PosedImage> views = TwoViews();
  const auto error_of = [](const ScaffoldFisherOptions& options) { return options.Validate(); };
  EXPECT_EQ(error_of(Options(FisherOutput::kRgb)), "");
  ScaffoldFisherOptions options = Options(FisherOutput::kRgb);
  options.render.background[2] = 0.25f;
  EXPECT_NE(error_of(options).find("render.background"), std::string::npos) << error_of(options);
  EXPECT_THROW(AccumulateScaffoldFisher(model, views, options), std::invalid_argument);
  options = Options(static_cast<FisherOutput>(7));
  EXPECT_NE(error_of(options).find("output"), std::string::npos) << error_of(options);
  options = Options(FisherOutput::kRgb);
  options.render.near_plane = 0;
  EXPECT_NE(error_of(options).find("render: near_plane"), std::string::npos) << error_of(options);
  options = Options(FisherOutput::kRgb);
  options.decode.near_plane = -1;
  EXPECT_NE(error_of(options).find("decode: near_plane"), std::string::npos) << error_of(options);

  ScaffoldGsModel broken = model;
  broken.features.pop_back();
  try {
    AccumulateScaffoldFisher(broken, views, Options(FisherOutput::kRgb));
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("ScaffoldGsModel"), std::string::npos) << e.what();
  }
  views[1].camera.fx = -1;
  try {
    AccumulateScaffoldFisher(model, views, Options(FisherOutput::kRgb));
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("view 1 (left)"), std::string::npos) << e.what();
  }
}

std::vector<std::string> Fields(const std::string& line) {
  std::vector<std::string> fields;
  std::stringstream in(line);
  std::string field;
  while (std::getline(in, field, ',')) fields.push_back(field);
  return fields;
}

std::string Formatted(double value) {
  char text[32];
  std::snprintf(text, sizeof text, "%.9g", value);
  return text;
}

TEST(ScaffoldFisher, CsvContract) {
  const ScaffoldGsModel model = RandomModel(Flavour{}, 4, 11);
  const ScaffoldFisherDiagonal fisher = AccumulateScaffoldFisher(model, TwoViews(), Options(FisherOutput::kRgb));
  const std::filesystem::path dir = std::filesystem::temp_directory_path();
  const std::string offsets_path = (dir / "ugs_scaffold_fisher_offsets.csv").string();
  const std::string features_path = (dir / "ugs_scaffold_fisher_features.csv").string();
  WriteScaffoldFisherCsv(offsets_path, features_path, fisher);

  std::ifstream offsets(offsets_path);
  std::string line;
  std::getline(offsets, line);
  EXPECT_EQ(line, "anchor,offset,x,y,z");
  std::size_t rows = 0;
  for (; std::getline(offsets, line); ++rows) {
    const std::vector<std::string> f = Fields(line);
    ASSERT_EQ(f.size(), 5u);
    EXPECT_EQ(f[0], std::to_string(rows / 4));
    EXPECT_EQ(f[1], std::to_string(rows % 4));
    for (int c = 0; c < 3; ++c) EXPECT_EQ(f[2 + c], Formatted(fisher.offsets[rows * 3 + c]));
  }
  EXPECT_EQ(rows, model.num_neural_gaussians());

  std::ifstream features(features_path);
  std::getline(features, line);
  EXPECT_EQ(line, "anchor,f_0,f_1,f_2,f_3,f_4,f_5,f_6,f_7");
  rows = 0;
  for (; std::getline(features, line); ++rows) {
    const std::vector<std::string> f = Fields(line);
    ASSERT_EQ(f.size(), 9u);
    EXPECT_EQ(f[0], std::to_string(rows));
    for (int i = 0; i < 8; ++i) EXPECT_EQ(f[1 + i], Formatted(fisher.features[rows * 8 + i]));
  }
  EXPECT_EQ(rows, model.num_anchors());
  std::filesystem::remove(offsets_path);
  std::filesystem::remove(features_path);

  const std::string missing = (dir / "ugs_no_such_dir" / "offsets.csv").string();
  try {
    WriteScaffoldFisherCsv(missing, features_path, fisher);
    FAIL() << "no exception";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(missing), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace ugs
