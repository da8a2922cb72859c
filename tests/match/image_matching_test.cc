// Detection + matching on images warped by known homographies, for every
// feature type: enough matches, and >= 90% of them where the warp says.
#include <gtest/gtest.h>

#include "match/match_test_util.h"
#include "ugs/match/matcher.h"

namespace ugs {
namespace {

struct Pair {
  Image query, render;
  Eigen::Matrix3d H;  // query pixel -> render pixel
};

Pair WarpedPair(int width, int height, uint64_t seed) {
  Pair p;
  p.query = test::TexturedImage(width, height, seed);
  p.H = test::MildHomography(width, height, 4.0, 1.04, Eigen::Vector2d(0.031 * width, -0.017 * width), 0.05);
  p.render = test::WarpImage(p.query, p.H, width, height);
  return p;
}

struct Expectation {
  FeatureType type;
  std::size_t min_matches;
};

void CheckAgreement(const Pair& p, FeatureType type, std::size_t min_matches, const std::string& what,
                    int sift_upsample_max_width = FeatureOptions{}.sift_upsample_max_width) {
  FeatureOptions f;
  f.type = type;
  f.sift_upsample_max_width = sift_upsample_max_width;
  const Features q = DetectFeatures(p.query, f), r = DetectFeatures(p.render, f);
  const auto matches = MatchFeatures(q, r, MatchOptions());
  const double agreeing = test::FractionAgreeing(matches, p.H, 2.0);
  EXPECT_GE(matches.size(), min_matches) << what << ": " << q.size() << " / " << r.size() << " features";
  EXPECT_GE(agreeing, 0.9) << what << ": " << matches.size() << " matches";
  for (const auto& m : matches) {
    ASSERT_GE(m.confidence, 0.f);
    ASSERT_LE(m.confidence, 1.f);
  }
}

TEST(ImageMatching, WarpedTextureAt256AgreesWithTheHomography) {
  const Pair p = WarpedPair(256, 192, 21);
  for (Expectation e : {Expectation{FeatureType::kRootSift, 200}, Expectation{FeatureType::kSift, 200},
                        Expectation{FeatureType::kOrb, 100}, Expectation{FeatureType::kAkaze, 40}}) {
    CheckAgreement(p, e.type, e.min_matches, std::string(FeatureTypeName(e.type)) + " 256x192");
  }
}

TEST(ImageMatching, WarpedTextureAt512AgreesWithTheHomography) {
  // 512 px is within the default sift_upsample_max_width: SIFT's doubled octave.
  const Pair p = WarpedPair(512, 384, 22);
  for (Expectation e : {Expectation{FeatureType::kRootSift, 300}, Expectation{FeatureType::kOrb, 200},
                        Expectation{FeatureType::kAkaze, 100}}) {
    CheckAgreement(p, e.type, e.min_matches, std::string(FeatureTypeName(e.type)) + " 512x384");
  }
  // Past it: the half-size detection path.
  CheckAgreement(p, FeatureType::kRootSift, 300, "rootsift 512x384, half-size detection", 320);
}

TEST(ImageMatching, SmallShiftOfARealPhoto) {
  const std::string path = test::FoxImagePath();
  if (path.empty()) GTEST_SKIP() << "fox photos not found under UGS_SHARED_DATA / ../shared/data (fox/images)";
  const Image photo = ResizeImage(ReadImage(path), 288, 512);  // portrait, 1080 x 1920
  const Eigen::Matrix3d H = test::MildHomography(photo.width, photo.height, 2.0, 1.0, Eigen::Vector2d(3.4, -2.2), 0.0);
  const Pair p{photo, test::WarpImage(photo, H, photo.width, photo.height), H};
  CheckAgreement(p, FeatureType::kRootSift, 100, "rootsift fox");
  CheckAgreement(p, FeatureType::kOrb, 50, "orb fox");
}

TEST(ImageMatching, RatioAndMutualFilterARepeatedPattern) {
  // Every feature has a dozen look-alikes one tile away.
  const Image query = test::RepeatedPattern(256, 192, 40, 3);
  const Eigen::Matrix3d H = test::MildHomography(256, 192, 0.0, 1.0, Eigen::Vector2d(3, 2), 0.0);
  const Image render = test::WarpImage(query, H, 256, 192);
  FeatureOptions f;
  const Features q = DetectFeatures(query, f), r = DetectFeatures(render, f);
  ASSERT_GT(q.size(), 100u);
  MatchOptions none;
  none.ratio = 1;
  none.mutual = false;
  MatchSummary s_none, s_ratio, s_mutual;
  const auto all = MatchFeatures(q, r, none, &s_none);
  MatchOptions ratio_only = none;
  ratio_only.ratio = 0.8;
  const auto ratio = MatchFeatures(q, r, ratio_only, &s_ratio);
  MatchOptions mutual_only = none;
  mutual_only.mutual = true;
  const auto mutual = MatchFeatures(q, r, mutual_only, &s_mutual);
  EXPECT_EQ(all.size(), q.size());
  EXPECT_LT(ratio.size(), all.size() / 4) << "ratio test kept " << ratio.size() << " of " << all.size();
  EXPECT_EQ(s_ratio.num_ratio_rejected, all.size() - ratio.size());
  EXPECT_GT(s_mutual.num_mutual_rejected, all.size() / 10);
  EXPECT_EQ(mutual.size() + s_mutual.num_mutual_rejected, all.size());
  // Without either filter, many matches land on the wrong tile; radius-limited
  // candidates (the render is close) bring the look-alikes out of reach.
  EXPECT_LT(test::FractionAgreeing(all, H, 2.0), 0.9);
  MatchOptions near;
  near.max_pixel_distance = 12;
  const auto local = MatchFeatures(q, r, near);
  EXPECT_GT(local.size(), ratio.size());
  EXPECT_GE(test::FractionAgreeing(local, H, 2.0), 0.9);
}

}  // namespace
}  // namespace ugs
