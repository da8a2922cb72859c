// VLAD: a descriptor worked by hand, the vocabulary's k-means, and the
// options' checks.
#include "ugs/retrieval/vlad.h"

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <cmath>
#include <random>

namespace ugs {
namespace {

Features FloatFeatures(const std::vector<std::vector<float>>& rows) {
  Features f;
  f.type = FeatureType::kRootSift;
  f.descriptor_dim = rows.empty() ? 0 : static_cast<int>(rows[0].size());
  for (const auto& r : rows) {
    f.keypoints.emplace_back(0.f, 0.f);
    f.float_descriptors.insert(f.float_descriptors.end(), r.begin(), r.end());
  }
  return f;
}

TEST(VladDescriptor, MatchesAHandWorkedExample) {
  // Words (0, 0) and (10, 0). (1, 1) is nearest word 0: residual (1, 1);
  // (9, 2) and (11, -1) are nearest word 1: residuals (-1, 2) + (1, -1) =
  // (0, 1). Intra-normalised: (1, 1) / sqrt 2 and (0, 1); then the whole
  // vector of norm sqrt 2 is divided by it.
  const std::vector<float> words = {0, 0, 10, 0};
  const std::vector<float> v = VladDescriptor(FloatFeatures({{1, 1}, {9, 2}, {11, -1}}), words, 2, 2);
  const double h = 0.5, r = 1 / std::sqrt(2.0);
  ASSERT_EQ(v.size(), 4u);
  EXPECT_NEAR(v[0], h, 1e-6);
  EXPECT_NEAR(v[1], h, 1e-6);
  EXPECT_NEAR(v[2], 0, 1e-6);
  EXPECT_NEAR(v[3], r, 1e-6);
}

TEST(VladDescriptor, AWordWithoutFeaturesStaysZeroAndNoFeaturesGiveZeros) {
  const std::vector<float> words = {0, 0, 10, 0, 0, 10};
  const std::vector<float> v = VladDescriptor(FloatFeatures({{1, 0}, {2, 0}}), words, 3, 2);
  EXPECT_EQ(v, (std::vector<float>{1, 0, 0, 0, 0, 0}));
  EXPECT_EQ(VladDescriptor(Features{}, words, 3, 2), std::vector<float>(6, 0.f));
}

TEST(VladDescriptor, RefusesMismatchedSizes) {
  EXPECT_THROW(VladDescriptor(FloatFeatures({{1, 1, 1}}), {0, 0, 10, 0}, 2, 2), std::invalid_argument);
  EXPECT_THROW(VladDescriptor(FloatFeatures({{1, 1}}), {0, 0, 10}, 2, 2), std::invalid_argument);
  Features binary = FloatFeatures({{1, 1}});
  binary.type = FeatureType::kOrb;
  EXPECT_THROW(VladDescriptor(binary, {0, 0, 10, 0}, 2, 2), std::invalid_argument);
}

// Three tight clusters of 4-vectors around known centres, spread over two
// "views".
std::vector<Features> ClusteredViews(std::uint64_t seed) {
  const std::vector<std::vector<float>> centres = {{0, 0, 0, 0}, {5, 5, 0, 0}, {0, 0, 5, 5}};
  std::mt19937_64 rng(seed);
  std::normal_distribution<float> noise(0.f, 0.1f);
  std::vector<std::vector<float>> a, b;
  for (int i = 0; i < 300; ++i) {
    std::vector<float> x = centres[i % 3];
    for (float& c : x) c += noise(rng);
    (i % 2 ? a : b).push_back(x);
  }
  return {FloatFeatures(a), FloatFeatures(b)};
}

TEST(TrainVladVocabulary, FindsTheClustersAndDependsOnTheSeedAlone) {
  VladOptions options;
  options.num_words = 3;
  const std::vector<float> words = TrainVladVocabulary(ClusteredViews(7), options);
  ASSERT_EQ(words.size(), 12u);
  // Every true centre has a word within 0.05 (the noise's mean over 100
  // samples is about 0.01 per coordinate).
  for (const std::vector<float>& centre : {std::vector<float>{0, 0, 0, 0}, {5, 5, 0, 0}, {0, 0, 5, 5}}) {
    double best = 1e9;
    for (int k = 0; k < 3; ++k) {
      double d = 0;
      for (int c = 0; c < 4; ++c) d += std::pow(words[4 * k + c] - centre[c], 2);
      best = std::min(best, std::sqrt(d));
    }
    EXPECT_LT(best, 0.05);
  }
  std::vector<float> one_thread;
  {
    tbb::global_control single(tbb::global_control::max_allowed_parallelism, 1);
    one_thread = TrainVladVocabulary(ClusteredViews(7), options);
  }
  EXPECT_EQ(one_thread, words);
}

TEST(TrainVladVocabulary, RefusesFewerFeaturesThanWordsAndBadOptions) {
  VladOptions options;
  options.num_words = 4;
  try {
    TrainVladVocabulary({FloatFeatures({{1, 1}, {2, 2}})}, options);
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("gave 2 features, fewer than num_words 4"), std::string::npos) << e.what();
  }
  options.num_words = 0;
  EXPECT_NE(options.Validate().find("num_words 0"), std::string::npos);
  options = {};
  options.working_width = 8;
  EXPECT_NE(options.Validate().find("working_width 8"), std::string::npos);
  options = {};
  options.max_training_descriptors = 2;
  EXPECT_NE(options.Validate().find("max_training_descriptors 2"), std::string::npos);
  EXPECT_EQ(VladOptions{}.Validate(), "");
}

}  // namespace
}  // namespace ugs
