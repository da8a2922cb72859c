// MatchFeatures on hand-made and random descriptors: known answers, and
// agreement with a brute-force reference on every search path (blocked
// GEMM, Hamming, spatial grid, masked all-pairs).
#include <gtest/gtest.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <random>

#include "ugs/match/matcher.h"

namespace ugs {
namespace {

Features FloatFeatures(const std::vector<Eigen::VectorXf>& descriptors, std::vector<Eigen::Vector2f> keypoints = {}) {
  Features f;
  f.type = FeatureType::kRootSift;
  f.descriptor_dim = descriptors.empty() ? 128 : int(descriptors[0].size());
  for (std::size_t i = 0; i < descriptors.size(); ++i) {
    f.float_descriptors.insert(f.float_descriptors.end(), descriptors[i].data(),
                               descriptors[i].data() + descriptors[i].size());
  }
  if (keypoints.empty()) {
    for (std::size_t i = 0; i < descriptors.size(); ++i) keypoints.emplace_back(float(i), 0.f);
  }
  f.keypoints = std::move(keypoints);
  return f;
}

Eigen::VectorXf Unit(std::initializer_list<float> v) {
  Eigen::VectorXf x(int(v.size()));
  int k = 0;
  for (float a : v) x[k++] = a;
  return x.normalized();
}

MatchOptions Plain(double ratio, bool mutual) {
  MatchOptions o;
  o.ratio = ratio;
  o.mutual = mutual;
  return o;
}

TEST(MatchOptions, ValidateNamesTheField) {
  EXPECT_EQ(MatchOptions().Validate(), "");
  MatchOptions o;
  o.ratio = 0;
  EXPECT_NE(o.Validate().find("ratio"), std::string::npos);
  o = MatchOptions();
  o.ratio = 1.5;
  EXPECT_NE(o.Validate().find("ratio"), std::string::npos);
  o = MatchOptions();
  o.max_pixel_distance = -1;
  EXPECT_NE(o.Validate().find("max_pixel_distance"), std::string::npos);
  o.max_pixel_distance = INFINITY;
  EXPECT_NE(o.Validate().find("max_pixel_distance"), std::string::npos);
  o = MatchOptions();
  o.max_matches = -3;
  EXPECT_NE(o.Validate().find("max_matches"), std::string::npos);
  const Features f = FloatFeatures({Unit({1, 0})});
  EXPECT_THROW(MatchFeatures(f, f, o), std::invalid_argument);
}

TEST(MatchConfidence, InUnitRangeAndDecreasingInTheRatio) {
  float previous = 2;
  for (double r = 0; r <= 1.0001; r += 0.01) {
    const float c = MatchConfidence(r);
    EXPECT_GE(c, 0.f);
    EXPECT_LE(c, 1.f);
    EXPECT_LT(c, previous) << r;
    previous = c;
  }
  EXPECT_EQ(MatchConfidence(0), 1.f);
  EXPECT_EQ(MatchConfidence(1), 0.f);
  EXPECT_EQ(MatchConfidence(7), 0.f);
  EXPECT_EQ(MatchConfidence(NAN), 0.f);
}

TEST(MatchFeatures, KnownAnswerWithConfidenceFromTheRatio) {
  // Query 0 is close to render 1 and far from everything else; query 1 is
  // halfway between renders 0 and 2 (ambiguous).
  const Features query = FloatFeatures({Unit({1, 0, 0, 0}), Unit({0, 1, 1, 0})});
  const Features render = FloatFeatures({Unit({0, 1, 0, 0}), Unit({1, 0.1f, 0, 0}), Unit({0, 0, 1, 0})});
  MatchSummary s;
  const auto matches = MatchFeatures(query, render, Plain(0.8, true), &s);
  ASSERT_EQ(matches.size(), 1u);
  EXPECT_EQ(matches[0].query_index, 0);
  EXPECT_EQ(matches[0].render_index, 1);
  EXPECT_EQ(matches[0].query_pixel, Eigen::Vector2d(0, 0));
  EXPECT_EQ(matches[0].render_pixel, Eigen::Vector2d(1, 0));
  const double d1 = (Unit({1, 0, 0, 0}) - Unit({1, 0.1f, 0, 0})).norm();
  const double d2 = (Unit({1, 0, 0, 0}) - Unit({0, 1, 0, 0})).norm();
  EXPECT_NEAR(matches[0].confidence, 1 - d1 / d2, 1e-5);
  EXPECT_EQ(s.num_query, 2u);
  EXPECT_EQ(s.num_render, 3u);
  EXPECT_EQ(s.num_pairs, 6u);
  EXPECT_EQ(s.num_with_neighbour, 2u);
  EXPECT_EQ(s.num_ratio_rejected, 1u);
  EXPECT_EQ(s.num_mutual_rejected, 0u);
  EXPECT_EQ(s.num_matches, 1u);
}

TEST(MatchFeatures, RatioThresholdIsStrict) {
  const Features query = FloatFeatures({Unit({1, 0, 0})});
  const Features render = FloatFeatures({Unit({1, 0.3f, 0}), Unit({1, -0.6f, 0.2f})});
  const double r = (Unit({1, 0, 0}) - Unit({1, 0.3f, 0})).norm() / (Unit({1, 0, 0}) - Unit({1, -0.6f, 0.2f})).norm();
  EXPECT_EQ(MatchFeatures(query, render, Plain(r * 1.001, false)).size(), 1u);
  EXPECT_EQ(MatchFeatures(query, render, Plain(r * 0.999, false)).size(), 0u);
  EXPECT_EQ(MatchFeatures(query, render, Plain(1.0, false)).size(), 1u);  // disabled
}

TEST(MatchFeatures, MutualCheckRejectsTheSecondSuitor) {
  // Both queries' nearest render feature is render 0, which prefers query 1.
  const Features query = FloatFeatures({Unit({1, 0.3f, 0}), Unit({1, 0.1f, 0})});
  const Features render = FloatFeatures({Unit({1, 0, 0}), Unit({0, 0, 1})});
  MatchSummary s;
  auto m = MatchFeatures(query, render, Plain(1.0, true), &s);
  ASSERT_EQ(m.size(), 1u);
  EXPECT_EQ(m[0].query_index, 1);
  EXPECT_EQ(s.num_mutual_rejected, 1u);
  EXPECT_EQ(MatchFeatures(query, render, Plain(1.0, false)).size(), 2u);
}

TEST(MatchFeatures, EqualDistancesAreAmbiguousAndTiesGoToTheLowerIndex) {
  const Features query = FloatFeatures({Unit({1, 0.2f, 0})});
  const Features render = FloatFeatures({Unit({0, 0, 1}), Unit({1, 0, 0}), Unit({1, 0, 0})});
  EXPECT_TRUE(MatchFeatures(query, render, Plain(0.99, false)).empty());
  const auto m = MatchFeatures(query, render, Plain(1.0, false));
  ASSERT_EQ(m.size(), 1u);
  EXPECT_EQ(m[0].render_index, 1);
  EXPECT_EQ(m[0].confidence, 0.f);
}

TEST(MatchFeatures, LoneCandidateIsComparedWithUnrelatedDescriptors) {
  // One render feature: d2 is the distance of orthogonal unit descriptors.
  const Features query = FloatFeatures({Unit({1, 0.5f, 0})});
  const Features render = FloatFeatures({Unit({1, 0, 0})});
  const auto m = MatchFeatures(query, render, Plain(0.8, true));
  ASSERT_EQ(m.size(), 1u);
  const double d1 = (Unit({1, 0.5f, 0}) - Unit({1, 0, 0})).norm();
  EXPECT_NEAR(m[0].confidence, 1 - d1 / std::sqrt(2.0), 1e-5);
}

TEST(MatchFeatures, EmptySidesGiveNoMatches) {
  const Features some = FloatFeatures({Unit({1, 0})});
  Features none = FloatFeatures({});
  none.descriptor_dim = 2;
  MatchSummary s;
  EXPECT_TRUE(MatchFeatures(some, none, MatchOptions(), &s).empty());
  EXPECT_EQ(s.num_pairs, 0u);
  EXPECT_TRUE(MatchFeatures(none, some, MatchOptions()).empty());
  EXPECT_TRUE(MatchFeatures(none, none, MatchOptions()).empty());
}

TEST(MatchFeatures, MismatchedFeaturesThrow) {
  Features a = FloatFeatures({Unit({1, 0, 0})});
  Features b = a;
  b.type = FeatureType::kSift;
  EXPECT_THROW(MatchFeatures(a, b, MatchOptions()), std::invalid_argument);
  b = FloatFeatures({Unit({1, 0})});
  EXPECT_THROW(MatchFeatures(a, b, MatchOptions()), std::invalid_argument);
  b = a;
  b.float_descriptors.pop_back();
  EXPECT_THROW(MatchFeatures(a, b, MatchOptions()), std::invalid_argument);
}

// ---- Random descriptors against a brute-force reference ----

struct Planted {
  Features query, render;
};

// n_query features; about 60% have a noisy copy among the render features,
// the rest of the render features are unrelated. Keypoints of a copy sit
// within 6 px of the original.
Planted RandomFeatures(FeatureType type, int n_query, int n_render, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> u(0, 1), pos(0, 500);
  std::normal_distribution<float> noise(0, 1);
  const bool binary = IsBinaryFeature(type);
  const int dim = type == FeatureType::kOrb ? 32 : type == FeatureType::kAkaze ? 61 : 128;
  Planted p;
  for (Features* f : {&p.query, &p.render}) {
    f->type = type;
    f->descriptor_dim = dim;
  }
  auto add_random = [&](Features* f, Eigen::Vector2f kp) {
    f->keypoints.push_back(kp);
    if (binary) {
      for (int k = 0; k < dim; ++k) f->binary_descriptors.push_back(uint8_t(rng()));
    } else {
      Eigen::VectorXf d(dim);
      for (int k = 0; k < dim; ++k) d[k] = u(rng) * u(rng);
      d.normalize();
      f->float_descriptors.insert(f->float_descriptors.end(), d.data(), d.data() + dim);
    }
  };
  for (int i = 0; i < n_query; ++i) add_random(&p.query, Eigen::Vector2f(pos(rng), pos(rng)));
  std::vector<int> sources;
  for (int i = 0; i < n_query; ++i) {
    if (u(rng) < 0.6f) sources.push_back(i);
  }
  for (int j = 0; j < n_render; ++j) {
    if (j < int(sources.size()) && j % 2 == 0) {
      const int i = sources[j];
      const Eigen::Vector2f kp = p.query.keypoints[i] + Eigen::Vector2f(noise(rng), noise(rng)) * 3.f;
      p.render.keypoints.push_back(kp);
      if (binary) {
        for (int k = 0; k < dim; ++k) {
          uint8_t b = p.query.binary_descriptors[std::size_t(i) * dim + k];
          for (int bit = 0; bit < 8; ++bit) {
            if (u(rng) < 0.12f) b ^= uint8_t(1 << bit);
          }
          p.render.binary_descriptors.push_back(b);
        }
      } else {
        Eigen::VectorXf d = Eigen::Map<const Eigen::VectorXf>(p.query.float_descriptors.data() + std::size_t(i) * dim, dim);
        for (int k = 0; k < dim; ++k) d[k] = std::max(0.f, d[k] + 0.03f * noise(rng));
        d.normalize();
        p.render.float_descriptors.insert(p.render.float_descriptors.end(), d.data(), d.data() + dim);
      }
    } else {
      add_random(&p.render, Eigen::Vector2f(pos(rng), pos(rng)));
    }
  }
  return p;
}

double Cost(const Features& a, int i, const Features& b, int j) {
  const int dim = a.descriptor_dim;
  double c = 0;
  for (int k = 0; k < dim; ++k) {
    if (IsBinaryFeature(a.type)) {
      c += std::popcount(unsigned(a.binary_descriptors[std::size_t(i) * dim + k] ^ b.binary_descriptors[std::size_t(j) * dim + k]));
    } else {
      const double d = double(a.float_descriptors[std::size_t(i) * dim + k]) - b.float_descriptors[std::size_t(j) * dim + k];
      c += d * d;
    }
  }
  return IsBinaryFeature(a.type) ? c : std::sqrt(c);
}

// All descriptor distances, in double precision.
Eigen::MatrixXd Distances(const Features& q, const Features& r) {
  Eigen::MatrixXd d(q.size(), r.size());
  for (int i = 0; i < int(q.size()); ++i) {
    for (int j = 0; j < int(r.size()); ++j) d(i, j) = Cost(q, i, r, j);
  }
  return d;
}

// The definition, pair by pair.
std::vector<Match2D> Reference(const Features& q, const Features& r, const Eigen::MatrixXd& distance,
                               const MatchOptions& o) {
  const int nq = int(q.size()), nr = int(r.size());
  auto near = [&](int i, int j) {
    return o.max_pixel_distance <= 0 || (q.keypoints[i] - r.keypoints[j]).norm() <= o.max_pixel_distance;
  };
  std::vector<int> render_best(nr, -1);
  std::vector<double> render_cost(nr, INFINITY);
  for (int j = 0; j < nr; ++j) {
    for (int i = 0; i < nq; ++i) {
      if (!near(i, j)) continue;
      const double c = distance(i, j);
      if (c < render_cost[j]) {
        render_cost[j] = c;
        render_best[j] = i;
      }
    }
  }
  std::vector<Match2D> out;
  for (int i = 0; i < nq; ++i) {
    int best = -1;
    double d1 = INFINITY, d2 = INFINITY;
    for (int j = 0; j < nr; ++j) {
      if (!near(i, j)) continue;
      const double c = distance(i, j);
      if (c < d1) {
        d2 = d1;
        d1 = c;
        best = j;
      } else if (c < d2) {
        d2 = c;
      }
    }
    if (best < 0) continue;
    if (!std::isfinite(d2)) d2 = IsBinaryFeature(q.type) ? 4.0 * q.descriptor_dim : std::sqrt(2.0);
    const double ratio = d2 > 0 ? std::min(1.0, d1 / d2) : 1.0;
    if (o.ratio < 1 && !(ratio < o.ratio)) continue;
    if (o.mutual && render_best[best] != i) continue;
    Match2D m;
    m.query_index = i;
    m.render_index = best;
    m.confidence = MatchConfidence(ratio);
    out.push_back(m);
  }
  return out;
}

void ExpectSameMatches(std::vector<Match2D> got, std::vector<Match2D> want, const std::string& what) {
  auto by_query = [](const Match2D& a, const Match2D& b) { return a.query_index < b.query_index; };
  std::sort(got.begin(), got.end(), by_query);
  std::sort(want.begin(), want.end(), by_query);
  ASSERT_EQ(got.size(), want.size()) << what;
  for (std::size_t k = 0; k < got.size(); ++k) {
    ASSERT_EQ(got[k].query_index, want[k].query_index) << what;
    ASSERT_EQ(got[k].render_index, want[k].render_index) << what;
    ASSERT_NEAR(got[k].confidence, want[k].confidence, 2e-5) << what;
  }
}

TEST(MatchFeatures, AgreesWithBruteForceOnEverySearchPath) {
  for (FeatureType type : {FeatureType::kRootSift, FeatureType::kOrb, FeatureType::kAkaze}) {
    // Sizes not multiples of the GEMM blocks (256 x 1024).
    const Planted p = RandomFeatures(type, 400, 1100, 11 + int(type));
    const Eigen::MatrixXd distance = Distances(p.query, p.render);
    for (double radius : {0.0, 12.0, 400.0}) {  // all pairs, grid, masked all-pairs
      for (bool mutual : {true, false}) {
        MatchOptions o = Plain(0.85, mutual);
        o.max_pixel_distance = radius;
        MatchSummary s;
        const auto got = MatchFeatures(p.query, p.render, o, &s);
        const std::string what = std::string(FeatureTypeName(type)) + " radius " + std::to_string(radius) +
                                 (mutual ? " mutual" : "");
        ExpectSameMatches(got, Reference(p.query, p.render, distance, o), what);
        EXPECT_GT(got.size(), 60u) << what;
        EXPECT_EQ(s.used_grid, radius == 12.0) << what;
        if (radius == 12.0) {
          EXPECT_LT(s.num_pairs, 400u * 1100u / 50) << what;
        }
        if (radius == 0.0) {
          EXPECT_EQ(s.num_pairs, 400u * 1100u) << what;
        }
        for (const auto& m : got) {
          if (radius > 0) {
            ASSERT_LE((m.query_pixel - m.render_pixel).norm(), radius + 1e-4) << what;
          }
        }
      }
    }
  }
}

// A radius far below a pixel must neither ask for a cell per nano-pixel
// (billions of cells: gigabytes, or an int overflow) nor change the answer:
// the grid's cells are capped per axis and stay exact.
TEST(MatchFeatures, ATinyRadiusIsExactWithoutAGiantGrid) {
  Planted p = RandomFeatures(FeatureType::kRootSift, 300, 900, 5);
  for (int k = 0; k < 40; ++k) p.query.keypoints[k] = p.render.keypoints[k];  // coincident pixels match
  const Eigen::MatrixXd distance = Distances(p.query, p.render);
  for (double radius : {1e-3, 1e-9, 1e-30}) {
    MatchOptions o = Plain(1.0, false);
    o.max_pixel_distance = radius;
    MatchSummary s;
    const auto got = MatchFeatures(p.query, p.render, o, &s);
    EXPECT_TRUE(s.used_grid) << radius;
    ExpectSameMatches(got, Reference(p.query, p.render, distance, o), "radius " + std::to_string(radius));
    EXPECT_GE(got.size(), 40u) << radius;
  }
}

TEST(MatchFeatures, SortedByConfidenceAndCappedByMaxMatches) {
  const Planted p = RandomFeatures(FeatureType::kRootSift, 300, 400, 5);
  MatchOptions o = Plain(0.9, true);
  const auto all = MatchFeatures(p.query, p.render, o);
  ASSERT_GT(all.size(), 60u);
  for (std::size_t k = 1; k < all.size(); ++k) {
    ASSERT_TRUE(all[k - 1].confidence > all[k].confidence ||
                (all[k - 1].confidence == all[k].confidence && all[k - 1].query_index < all[k].query_index));
  }
  o.max_matches = 50;
  const auto top = MatchFeatures(p.query, p.render, o);
  ASSERT_EQ(top.size(), 50u);
  for (std::size_t k = 0; k < top.size(); ++k) EXPECT_EQ(top[k].query_index, all[k].query_index);
}

TEST(MatchFeatures, Deterministic) {
  const Planted p = RandomFeatures(FeatureType::kRootSift, 500, 600, 9);
  const auto a = MatchFeatures(p.query, p.render, MatchOptions());
  const auto b = MatchFeatures(p.query, p.render, MatchOptions());
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t k = 0; k < a.size(); ++k) {
    EXPECT_EQ(a[k].query_index, b[k].query_index);
    EXPECT_EQ(a[k].render_index, b[k].render_index);
    EXPECT_EQ(a[k].confidence, b[k].confidence);
  }
}

}  // namespace
}  // namespace ugs
