// Retrieval over indexed views: procedural places found again from warped,
// dimmed copies; the same index on any thread count; the index's checks; and
// the real fox photos (skipped where ../shared/data is absent).
#include "ugs/retrieval/retrieval.h"

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>

#include "match/match_test_util.h"
#include "ugs/formats/camera_set.h"
#include "ugs/formats/pose.h"
#include "ugs/formats/split.h"

namespace ugs {
namespace {

constexpr int kWidth = 320, kHeight = 240;

PinholeCamera TestCamera() {
  PinholeCamera c;
  c.width = kWidth;
  c.height = kHeight;
  c.fx = c.fy = 300;
  c.cx = 159.5;
  c.cy = 119.5;
  return c;
}

// Place p: a textured picture of its own seed, at a pose of its own.
std::vector<IndexedView> Places(int n) {
  std::vector<IndexedView> views;
  for (int p = 0; p < n; ++p) {
    views.push_back({"place" + std::to_string(p), TestCamera(),
                     Rigid3d(Eigen::Quaterniond::Identity(), Eigen::Vector3d(p, 0, 0))});
  }
  return views;
}

Image PlaceImage(std::size_t p) { return test::TexturedImage(kWidth, kHeight, 100 + p); }

// The place seen again: rotated 4 degrees, 8 % closer, shifted, darker.
Image Revisited(std::size_t p) {
  const Eigen::Matrix3d H = test::MildHomography(kWidth, kHeight, 4, 1.08, Eigen::Vector2d(9, -6), 1e-5);
  Image image = test::WarpImage(PlaceImage(p), H, kWidth, kHeight);
  for (float& v : image.data) v *= 0.8f;
  return image;
}

VladOptions SmallVocabulary() {
  VladOptions options;
  options.num_words = 16;
  return options;
}

TEST(Retrieval, FindsEachPlaceFromAWarpedDarkerCopy) {
  const int n = 8;
  const RetrievalIndex index = BuildRetrievalIndex(Places(n), PlaceImage, "photos", SmallVocabulary());
  ASSERT_EQ(index.Validate(), "");
  EXPECT_EQ(index.views.size(), std::size_t(n));
  EXPECT_EQ(index.feature_dim, 128);
  for (int p = 0; p < n; ++p) {
    const std::vector<RetrievedView> top = Retrieve(index, QueryDescriptor(index, Revisited(p), TestCamera()), 2);
    ASSERT_EQ(top.size(), 2u);
    EXPECT_EQ(top[0].view, p) << "place " << p;
    std::printf("place %d: own %.3f, next %.3f\n", p, top[0].similarity, top[1].similarity);
    // Measured (2026-12-22): the own place 0.38-0.50, the next at most 0.044.
    EXPECT_GT(top[0].similarity, top[1].similarity + 0.2) << "place " << p;
  }
}

TEST(Retrieval, TheIndexDoesNotDependOnTheThreadCount) {
  const RetrievalIndex two = BuildRetrievalIndex(Places(4), PlaceImage, "renders", SmallVocabulary());
  RetrievalIndex one;
  {
    tbb::global_control single(tbb::global_control::max_allowed_parallelism, 1);
    one = BuildRetrievalIndex(Places(4), PlaceImage, "renders", SmallVocabulary());
  }
  EXPECT_EQ(one.vocabulary, two.vocabulary);
  EXPECT_EQ(one.descriptors, two.descriptors);
  EXPECT_EQ(two.source, "renders");
}

TEST(Retrieval, TopKAndErrors) {
  const RetrievalIndex index = BuildRetrievalIndex(Places(3), PlaceImage, "photos", SmallVocabulary());
  const std::vector<float> q = QueryDescriptor(index, Revisited(1), TestCamera());
  const std::vector<RetrievedView> all = Retrieve(index, q, 10);
  ASSERT_EQ(all.size(), 3u);  // capped at the number of views
  EXPECT_GE(all[0].similarity, all[1].similarity);
  EXPECT_GE(all[1].similarity, all[2].similarity);
  EXPECT_THROW(Retrieve(index, q, 0), std::invalid_argument);
  EXPECT_THROW(Retrieve(index, std::vector<float>(5, 0.f), 1), std::invalid_argument);
  EXPECT_THROW(BuildRetrievalIndex({}, PlaceImage, "photos", SmallVocabulary()), std::invalid_argument);
  std::vector<IndexedView> bad = Places(2);
  bad[1].camera.fx = -1;
  EXPECT_THROW(BuildRetrievalIndex(bad, PlaceImage, "photos", SmallVocabulary()), std::invalid_argument);
}

TEST(RetrievalIndex, ValidateNamesWhatIsWrong) {
  const RetrievalIndex good = BuildRetrievalIndex(Places(2), PlaceImage, "photos", SmallVocabulary());
  ASSERT_EQ(good.Validate(), "");
  const auto expect = [&](auto mutate, const std::string& words) {
    RetrievalIndex index = good;
    mutate(index);
    EXPECT_NE(index.Validate().find(words), std::string::npos) << index.Validate();
  };
  expect([](RetrievalIndex& i) { i.recipe = "netvlad"; }, "recipe \"netvlad\"");
  expect([](RetrievalIndex& i) { i.source = "video"; }, "source \"video\"");
  expect([](RetrievalIndex& i) { i.num_words = 0; }, "num_words 0");
  expect([](RetrievalIndex& i) { i.vocabulary.pop_back(); }, "vocabulary holds");
  expect([](RetrievalIndex& i) { i.descriptors.push_back(0); }, "descriptors hold");
  expect([](RetrievalIndex& i) { i.descriptors[3] = NAN; }, "descriptors[3]");
  expect([](RetrievalIndex& i) { i.descriptors[0] += 0.5f; }, "views[0] have norm");
  expect([](RetrievalIndex& i) { i.views[1].name.clear(); }, "views[1].name is empty");
  expect([](RetrievalIndex& i) { i.views[1].camera.distortion.k1 = 0.1; }, "views[1].camera has distortion");
  expect([](RetrievalIndex& i) { i.views[0].camera.width = 0; }, "views[0].camera");
}

// ---- the real fox photos: 50 training photos indexed, the 17 test photos
// retrieved. The truly nearest training view of a test photo is the one
// whose optical axis is closest in angle among the 5 nearest camera centres.

std::filesystem::path FoxFolder() {
  const char* env = std::getenv("UGS_SHARED_DATA");
  return std::filesystem::path(env != nullptr && *env != '\0' ? env : UGS_SHARED_DATA_DIR) / "fox";
}

double AxisAngleDeg(const Rigid3d& a, const Rigid3d& b) {
  const Eigen::Vector3d za = a.rotation.inverse() * Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d zb = b.rotation.inverse() * Eigen::Vector3d::UnitZ();
  return std::acos(std::clamp(za.dot(zb), -1.0, 1.0)) * 180 / M_PI;
}


TEST(FoxRetrieval, TestPhotosRetrieveTrainingPhotosTakenFromNearby) {
  const std::filesystem::path folder = FoxFolder();
  if (!std::filesystem::exists(folder / "transforms.json") || !std::filesystem::exists(folder / "split.json")) {
    GTEST_SKIP() << "real data absent: " << folder << " (set UGS_SHARED_DATA)";
  }
  const CameraSet set = ReadTransformsJson((folder / "transforms.json").string());
  const TrainTestSplit split = ReadSplitJson((folder / "split.json").string(), set);
  std::map<std::string, const PosedImage*> by_name;
  for (const PosedImage& p : set.images) by_name[p.name] = &p;
  std::vector<IndexedView> train;
  std::vector<std::string> paths;
  for (const std::string& name : split.train) {
    const PosedImage& p = *by_name.at(name);
    train.push_back({p.name, p.camera, p.cam_from_world});
    paths.push_back(p.image_path);
  }
  const RetrievalIndex index =
      BuildRetrievalIndex(train, [&](std::size_t k) { return ReadImage(paths[k]); }, "photos", VladOptions{});
  int top1_near = 0;
  std::vector<double> angles;
  for (const std::string& name : split.test) {
    const PosedImage& query = *by_name.at(name);
    const std::vector<RetrievedView> top =
        Retrieve(index, QueryDescriptor(index, ReadImage(query.image_path), query.camera), 1);
    const Rigid3d& found = index.views[top[0].view].cam_from_world;
    angles.push_back(AxisAngleDeg(found, query.cam_from_world));
    // Rank of the retrieved view's centre among the training centres by
    // distance to the query's.
    const double d = (CameraCentreInWorld(found) - CameraCentreInWorld(query.cam_from_world)).norm();
    int closer = 0;
    for (const RetrievalView& v : index.views) closer += (CameraCentreInWorld(v.cam_from_world) - CameraCentreInWorld(query.cam_from_world)).norm() < d;
    top1_near += closer < 5;
  }
  std::sort(angles.begin(), angles.end());
  std::printf("fox retrieval: %d of %zu test photos retrieve a top-1 view among the 5 nearest; median axis angle %.1f deg\n",
              top1_near, split.test.size(), angles[angles.size() / 2]);
  // Measured (2026-12-22): 17 of 17, median 2.6 deg (docs/retrieval.md).
  EXPECT_GE(top1_near, 16) << "of " << split.test.size();
  EXPECT_LT(angles[angles.size() / 2], 6.0);
}

}  // namespace
}  // namespace ugs
