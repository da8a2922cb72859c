// ugs-map inspect's JSON contract on a hand-made cloud whose percentiles are
// known in closed form.
#include "ugs/mapper/inspect.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "ugs/formats/splat_io.h"

namespace ugs {
namespace {

constexpr int kCount = 101;

// Gaussian with rank r (0..100) gets opacity 0.01 + 0.0098 r, scales
// (s, 2 s, s / 2) with s = 0.001 (r + 1), mean (0.01 r, -r, 5). They are
// stored in a scrambled order so that the summary has to sort.
GaussianCloud RankedCloud() {
  GaussianCloud cloud;
  cloud.sh_degree = 0;
  cloud.resize(kCount);
  for (int i = 0; i < kCount; ++i) {
    const int r = (i * 37) % kCount;  // 37 is coprime with 101: a permutation
    const double opacity = 0.01 + 0.0098 * r;
    const double s = 0.001 * (r + 1);
    cloud.means[3 * i + 0] = float(0.01 * r);
    cloud.means[3 * i + 1] = float(-r);
    cloud.means[3 * i + 2] = 5.f;
    cloud.log_scales[3 * i + 0] = float(std::log(s));
    cloud.log_scales[3 * i + 1] = float(std::log(2 * s));
    cloud.log_scales[3 * i + 2] = float(std::log(0.5 * s));
    cloud.rotations[4 * i] = 1.f;
    cloud.opacity_logits[i] = float(std::log(opacity / (1 - opacity)));
  }
  return cloud;
}

void ExpectDistribution(const nlohmann::json& d, double (*expected)(double), double tolerance) {
  ASSERT_TRUE(d.is_object());
  const char* keys[] = {"p1", "p5", "p25", "p50", "p75", "p95", "p99"};
  const double ps[] = {1, 5, 25, 50, 75, 95, 99};
  ASSERT_EQ(d.size(), 7u);
  for (int k = 0; k < 7; ++k) {
    ASSERT_TRUE(d.contains(keys[k])) << keys[k];
    EXPECT_NEAR(d[keys[k]].get<double>(), expected(ps[k]), tolerance) << keys[k];
  }
}

TEST(PercentileTest, InterpolatesBetweenClosestRanks) {
  EXPECT_DOUBLE_EQ(Percentile({3, 1, 2}, 50), 2.0);
  EXPECT_DOUBLE_EQ(Percentile({1, 2, 3, 4}, 50), 2.5);
  EXPECT_DOUBLE_EQ(Percentile({10, 0}, 25), 2.5);
  EXPECT_DOUBLE_EQ(Percentile({4}, 99), 4.0);
  EXPECT_DOUBLE_EQ(Percentile({1, 2, 3}, 0), 1.0);
  EXPECT_DOUBLE_EQ(Percentile({1, 2, 3}, 100), 3.0);
  EXPECT_TRUE(std::isnan(Percentile({}, 50)));
}

TEST(InspectTest, FileSummaryHasTheContractKeysInOrderAndCorrectValues) {
  const std::filesystem::path path =
      std::filesystem::temp_directory_path() / ("ugs_inspect_test_" + std::to_string(::getpid()) + ".ply");
  const GaussianCloud cloud = RankedCloud();
  WriteInriaPly(path.string(), cloud);
  const nlohmann::ordered_json summary = nlohmann::ordered_json::parse(InspectMap(path.string()));

  std::vector<std::string> keys;
  for (const auto& item : summary.items()) keys.push_back(item.key());
  const std::vector<std::string> contract = {"file", "format", "model", "count", "sh_degree", "bounds", "opacity",
                                             "scale_max", "scale_min", "file_size_bytes", "memory_bytes"};
  EXPECT_EQ(keys, contract);

  EXPECT_EQ(summary["file"], path.string());
  EXPECT_EQ(summary["format"], SplatFormatName(SplatFormat::kInriaPly));
  EXPECT_EQ(summary["count"], kCount);
  EXPECT_EQ(summary["sh_degree"], 0);
  EXPECT_EQ(summary["file_size_bytes"].get<std::uintmax_t>(), std::filesystem::file_size(path));
  EXPECT_EQ(summary["memory_bytes"].get<std::size_t>(), cloud.ByteSize());

  const auto& bounds = summary["bounds"];
  EXPECT_NEAR(bounds["min"][0].get<double>(), 0.0, 1e-6);
  EXPECT_NEAR(bounds["max"][0].get<double>(), 1.0, 1e-6);
  EXPECT_NEAR(bounds["min"][1].get<double>(), -100.0, 1e-6);
  EXPECT_NEAR(bounds["max"][1].get<double>(), 0.0, 1e-6);
  EXPECT_NEAR(bounds["p1"][0].get<double>(), 0.01, 1e-6);
  EXPECT_NEAR(bounds["p99"][0].get<double>(), 0.99, 1e-6);
  EXPECT_NEAR(bounds["p1"][1].get<double>(), -99.0, 1e-5);
  EXPECT_NEAR(bounds["p99"][2].get<double>(), 5.0, 1e-6);

  // With 101 values, percentile p sits exactly on rank p.
  ExpectDistribution(summary["opacity"], [](double p) { return 0.01 + 0.0098 * p; }, 1e-6);
  ExpectDistribution(summary["scale_max"], [](double p) { return 2 * 0.001 * (p + 1); }, 1e-7);
  ExpectDistribution(summary["scale_min"], [](double p) { return 0.5 * 0.001 * (p + 1); }, 1e-7);
  std::filesystem::remove(path);
}

TEST(InspectTest, EmptyCloudHasNullDistributions) {
  GaussianCloud empty;
  const nlohmann::json summary = nlohmann::json::parse(InspectGaussianCloud(empty));
  EXPECT_EQ(summary["count"], 0);
  EXPECT_TRUE(summary["bounds"].is_null());
  EXPECT_TRUE(summary["opacity"].is_null());
  EXPECT_TRUE(summary["scale_max"].is_null());
  EXPECT_EQ(summary["memory_bytes"], 0);
}

TEST(InspectTest, MissingFileThrowsNamingIt) {
  try {
    InspectMap("/no/such/map.ply");
    FAIL() << "expected a throw";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("/no/such/map.ply"), std::string::npos) << e.what();
  }
}

// The real splats in the shared data folder (optional: skipped without it).
std::filesystem::path SharedData() {
  if (const char* env = std::getenv("UGS_SHARED_DATA"); env != nullptr && *env != '\0') return env;
  return UGS_SHARED_DATA_DIR;
}

TEST(InspectTest, RealSplatsFromTheSharedData) {
  const std::filesystem::path splats = SharedData() / "splats";
  if (!std::filesystem::exists(splats)) GTEST_SKIP() << splats << " not found (set UGS_SHARED_DATA)";
  const std::pair<const char*, int> files[] = {{"playcanvas_biker.compressed.ply", 152746},
                                               {"playcanvas_biker.spz", 152746},
                                               {"playcanvas_guitar.compressed.ply", 90854},
                                               {"gshairlod_donut_fused.ply", 45624}};
  for (const auto& [name, count] : files) {
    const std::filesystem::path path = splats / name;
    if (!std::filesystem::exists(path)) continue;
    const nlohmann::json summary = nlohmann::json::parse(InspectMap(path.string()));
    EXPECT_EQ(summary["count"], count) << name;
    EXPECT_EQ(summary["sh_degree"], 0) << name;
    const auto& opacity = summary["opacity"];
    EXPECT_LE(opacity["p1"].get<double>(), opacity["p50"].get<double>()) << name;
    EXPECT_LE(opacity["p50"].get<double>(), opacity["p99"].get<double>()) << name;
    EXPECT_GE(opacity["p1"].get<double>(), 0.0) << name;
    EXPECT_LE(opacity["p99"].get<double>(), 1.0) << name;
    for (int axis = 0; axis < 3; ++axis) {
      EXPECT_LE(summary["bounds"]["min"][axis].get<double>(), summary["bounds"]["p1"][axis].get<double>());
      EXPECT_LE(summary["bounds"]["p99"][axis].get<double>(), summary["bounds"]["max"][axis].get<double>());
    }
  }
}

}  // namespace
}  // namespace ugs
