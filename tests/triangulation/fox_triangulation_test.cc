// The triangulator on the real fox photos (../shared/data/fox), at a quarter
// of their size: every other training photo of split.json. Skips when the
// data is absent.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "ugs/formats/camera_set.h"
#include "ugs/formats/image.h"
#include "ugs/triangulation/triangulation.h"

namespace ugs {
namespace {

namespace fs = std::filesystem;

fs::path FoxFolder() {
  const char* env = std::getenv("UGS_SHARED_DATA");
  return fs::path(env != nullptr && *env != '\0' ? env : UGS_SHARED_DATA_DIR) / "fox";
}

TEST(FoxTriangulationTest, ManyPointsWithLowReprojectionError) {
  const fs::path folder = FoxFolder();
  if (!fs::exists(folder / "transforms.json") || !fs::exists(folder / "split.json")) {
    GTEST_SKIP() << "real data absent: " << folder << " (set UGS_SHARED_DATA)";
  }
  const CameraSet set = ReadTransformsJson((folder / "transforms.json").string());
  std::ifstream split_file(folder / "split.json");
  const nlohmann::json split = nlohmann::json::parse(split_file);
  std::map<std::string, const PosedImage*> by_name;
  for (const PosedImage& p : set.images) by_name[p.name] = &p;
  std::vector<const PosedImage*> train;
  for (std::size_t k = 0; k < split.at("train").size(); k += 2) train.push_back(by_name.at(split["train"][k]));
  ASSERT_EQ(train.size(), 25u);

  std::vector<Image> images(train.size());
  std::vector<TriangulationView> views(train.size());
  for (std::size_t k = 0; k < train.size(); ++k) {
    const PinholeCamera camera = train[k]->camera.WithoutDistortion().Scaled(train[k]->camera.width / 4);
    images[k] = ResizeImage(UndistortImage(ReadImage(train[k]->image_path), train[k]->camera), camera.width,
                            camera.height);
    views[k] = {&images[k], nullptr, camera, train[k]->cam_from_world};
  }
  ASSERT_EQ(images[0].width, 270);
  ASSERT_EQ(images[0].height, 480);

  TriangulationSummary s;
  const TriangulatedPoints points = TriangulatePoints(views, TriangulationOptions{}, &s);
  EXPECT_GT(s.num_points, 3000u);
  EXPECT_LT(s.median_reprojection_error_px, 0.5);
  for (std::size_t n : s.points_per_view) EXPECT_GT(n, 100u);
  // The points gather where the cameras look (the fox, on its wall), not
  // spread along the rays: about their centroid, half lie within 3/4 of the
  // nearest camera's distance and nine tenths within the median camera's
  // (measured: 2.2 and 4.0 against 3.5 and 4.7).
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& p : points.points_in_world) centre += p;
  centre /= double(points.points_in_world.size());
  std::vector<double> camera_distance, point_distance;
  for (const TriangulationView& v : views) camera_distance.push_back((CameraCentreInWorld(v.cam_from_world) - centre).norm());
  for (const Eigen::Vector3d& p : points.points_in_world) point_distance.push_back((p - centre).norm());
  std::sort(camera_distance.begin(), camera_distance.end());
  std::sort(point_distance.begin(), point_distance.end());
  EXPECT_LT(point_distance[point_distance.size() / 2], 0.75 * camera_distance.front());
  EXPECT_LT(point_distance[point_distance.size() * 9 / 10], camera_distance[camera_distance.size() / 2]);
  // Each point is in front of every camera that observes it; at least of two.
  for (const Eigen::Vector3d& p : points.points_in_world) {
    int in_front = 0;
    for (const TriangulationView& v : views) in_front += (v.cam_from_world * p).z() > 0;
    ASSERT_GE(in_front, 2);
  }
}

}  // namespace
}  // namespace ugs
