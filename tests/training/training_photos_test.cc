#include "ugs/training/training_photos.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "ugs/formats/error.h"
#include "ugs/training/scaffold_init.h"

namespace ugs {
namespace {
namespace fs = std::filesystem;

class TrainingPhotosTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("ugs_training_photos_" + std::to_string(::getpid()));
    fs::create_directories(dir_ / "images");
    fs::create_directories(dir_ / "masks");
    for (int i = 0; i < 5; ++i) {
      PosedImage image;
      image.name = "images/" + std::to_string(i) + ".png";
      image.camera.width = 40;
      image.camera.height = 30;
      image.camera.fx = image.camera.fy = 35;
      image.camera.cx = 21.5;
      image.camera.cy = 13.5;
      image.cam_from_world.translation = Eigen::Vector3d(0.1 * i, 0, 0);
      set_.images.push_back(image);
      Image rgb(40, 30, 3);
      for (int y = 0; y < 30; ++y)
        for (int x = 0; x < 40; ++x)
          for (int c = 0; c < 3; ++c) rgb.at(x, y, c) = ((x / 4 + y / 4) % 2) * 0.8f + 0.1f * c;
      WritePng((dir_ / image.name).string(), rgb);
      Image mask(40, 30, 1);
      for (int y = 0; y < 30; ++y)
        for (int x = 20; x < 40; ++x) mask.at(x, y, 0) = 1.0f;
      WritePng((dir_ / "masks" / (std::to_string(i) + ".png")).string(), mask);
    }
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string Write(const std::string& name, const std::string& text) {
    std::ofstream((dir_ / name).string()) << text;
    return (dir_ / name).string();
  }

  fs::path dir_;
  CameraSet set_;
};

TEST_F(TrainingPhotosTest, DownscalesWithTheCameraInThePixelCentreConvention) {
  TrainingPhotoOptions options;
  options.images_dir = dir_.string();
  options.downscale = 2;
  const std::vector<TrainingPhoto> photos = LoadTrainingPhotos(set_, {"images/3.png", "images/1.png"}, options);
  ASSERT_EQ(photos.size(), 2u);
  EXPECT_EQ(photos[0].name, "images/3.png");
  EXPECT_EQ(photos[0].rgb.width, 20);
  EXPECT_EQ(photos[0].rgb.height, 15);
  EXPECT_DOUBLE_EQ(photos[0].camera.fx, 17.5);
  EXPECT_DOUBLE_EQ(photos[0].camera.cx, (21.5 + 0.5) / 2 - 0.5);
  EXPECT_DOUBLE_EQ(photos[0].camera.cy, (13.5 + 0.5) / 2 - 0.5);
  EXPECT_DOUBLE_EQ(photos[0].cam_from_world.translation.x(), 0.3);
  // Area filtering: a 2x2 block of the 4x4 checker keeps its value.
  EXPECT_NEAR(photos[0].rgb.at(0, 0, 0), 0.0f, 1e-6);
  EXPECT_NEAR(photos[0].rgb.at(2, 0, 0), 0.8f, 2e-3);
}

TEST_F(TrainingPhotosTest, UndistortsToThePinholeWithTheSamePrincipalPoint) {
  set_.images[0].camera.distortion.k1 = 0.05;
  TrainingPhotoOptions options;
  options.images_dir = dir_.string();
  const TrainingPhoto photo = LoadTrainingPhotos(set_, {"images/0.png"}, options)[0];
  EXPECT_TRUE(photo.camera.distortion.IsZero());
  EXPECT_DOUBLE_EQ(photo.camera.cx, 21.5);
  EXPECT_DOUBLE_EQ(photo.camera.fx, 35);
  // The image changed (resampled), away from the principal point.
  const TrainingPhoto plain = LoadTrainingPhotos(set_, {"images/1.png"}, options)[0];
  double difference = 0;
  for (std::size_t e = 0; e < photo.rgb.data.size(); ++e) difference += std::abs(photo.rgb.data[e] - plain.rgb.data[e]);
  EXPECT_GT(difference, 1.0);
  // Where the pinhole sees beyond the photo (its corners, for k1 > 0) is masked.
  ASSERT_EQ(photo.mask.size(), 40u * 30u);
  EXPECT_EQ(photo.mask[0], 0.0f);
  EXPECT_EQ(photo.mask[15 * 40 + 20], 1.0f);
  EXPECT_TRUE(plain.mask.empty());
}

TEST_F(TrainingPhotosTest, ReadsMasksAndRejectsMissingOnes) {
  TrainingPhotoOptions options;
  options.images_dir = dir_.string();
  options.masks_dir = (dir_ / "masks").string();
  const TrainingPhoto photo = LoadTrainingPhotos(set_, {"images/2.png"}, options)[0];
  ASSERT_EQ(photo.mask.size(), 40u * 30u);
  EXPECT_EQ(photo.mask[0], 0.0f);
  EXPECT_EQ(photo.mask[39], 1.0f);
  fs::remove(dir_ / "masks" / "4.png");
  try {
    LoadTrainingPhotos(set_, {"images/4.png"}, options);
    FAIL() << "no throw";
  } catch (const FormatError& e) {
    EXPECT_NE(std::string(e.what()).find("images/4.png"), std::string::npos) << e.what();
  }
}

TEST_F(TrainingPhotosTest, RejectsUnknownNamesMissingFilesAndWrongSizes) {
  TrainingPhotoOptions options;
  options.images_dir = dir_.string();
  EXPECT_THROW(LoadTrainingPhotos(set_, {"images/9.png"}, options), std::invalid_argument);
  fs::remove(dir_ / "images" / "1.png");
  EXPECT_THROW(LoadTrainingPhotos(set_, {"images/1.png"}, options), FormatError);
  set_.images[2].camera.width = 41;
  EXPECT_THROW(LoadTrainingPhotos(set_, {"images/2.png"}, options), std::invalid_argument);
  options.downscale = 0.5;
  EXPECT_THROW(LoadTrainingPhotos(set_, {"images/0.png"}, options), std::invalid_argument);
}

TEST(ScaffoldInit, AnchorsOnTheVoxelGridWithNeighbourScales) {
  std::vector<Eigen::Vector3d> points;
  for (int i = 0; i < 10; ++i) points.emplace_back(0.1 * i + 0.004, 0.002, 0.0);
  points.emplace_back(0.0, 0.0, 0.001);  // the same voxel as point 0
  ScaffoldInitOptions options;
  options.config.voxel_size = 0.1;
  options.config.feat_dim = 8;
  options.config.n_offsets = 3;
  ScaffoldInitSummary summary;
  const ScaffoldGsModel m = InitialScaffoldModel(points, options, 4, &summary);
  EXPECT_EQ(summary.num_anchors, 10u);
  EXPECT_EQ(m.anchors.size(), 30u);
  for (int a = 0; a < 10; ++a) EXPECT_NEAR(m.anchors[3 * a], 0.1 * a, 1e-6);  // sorted, on the grid
  // Neighbours at 0.1, 0.1 and 0.2 for an inner anchor: sqrt((0.01 + 0.01 + 0.04) / 3).
  EXPECT_NEAR(m.scalings[6 * 5], std::log(std::sqrt(0.06 / 3)), 1e-5);
  EXPECT_EQ(m.scalings[6 * 5], m.scalings[6 * 5 + 5]);
  for (float f : m.features) EXPECT_EQ(f, 0.0f);
  for (float o : m.offsets) EXPECT_EQ(o, 0.0f);
  EXPECT_EQ(m.offsets.size(), 90u);
  EXPECT_EQ(m.Validate(), "");
  // Automatic voxel size: the points' spacing.
  options.config.voxel_size = 0;
  const ScaffoldGsModel automatic = InitialScaffoldModel(points, options, 4, &summary);
  EXPECT_TRUE(summary.voxel_size_automatic);
  EXPECT_GT(summary.voxel_size, 0.05);
  EXPECT_LT(summary.voxel_size, 0.2);
  EXPECT_THROW(InitialScaffoldModel({}, options, 4), std::invalid_argument);
  points[3].x() = std::nan("");
  EXPECT_THROW(InitialScaffoldModel(points, options, 4), std::invalid_argument);
}

}  // namespace
}  // namespace ugs
