#include <gtest/gtest.h>

#include <cstdint>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

#include "test_util.h"
#include "ugs/formats/camera_set.h"
#include "ugs/formats/error.h"

namespace ugs {
namespace {

namespace fs = std::filesystem;
using test::TempDir;
using test::WriteText;

// COLMAP's binary layout, written field by field (little-endian host).
class BinaryWriter {
 public:
  template <typename T>
  BinaryWriter& Put(T value) {
    const std::size_t offset = bytes_.size();
    bytes_.resize(offset + sizeof(T));
    std::memcpy(bytes_.data() + offset, &value, sizeof(T));
    return *this;
  }
  BinaryWriter& PutString(const std::string& text) {
    bytes_.insert(bytes_.end(), text.begin(), text.end());
    bytes_.push_back('\0');
    return *this;
  }
  // The bytes, without the last drop of them.
  std::string Bytes(std::size_t drop = 0) const {
    return std::string(bytes_.begin(), bytes_.end() - drop);
  }

 private:
  std::vector<char> bytes_;
};

struct BinaryModel {
  BinaryWriter cameras, images, points;

  void Write(const fs::path& folder) const {
    fs::create_directories(folder);
    WriteText((folder / "cameras.bin").string(), cameras.Bytes());
    WriteText((folder / "images.bin").string(), images.Bytes());
    WriteText((folder / "points3D.bin").string(), points.Bytes());
  }
};

void PutCamera(BinaryWriter* w, uint32_t id, int32_t model, uint64_t width, uint64_t height,
               const std::vector<double>& params) {
  w->Put(id).Put(model).Put(width).Put(height);
  for (const double p : params) w->Put(p);
}

void PutImage(BinaryWriter* w, uint32_t id, const Eigen::Vector4d& q, const Eigen::Vector3d& t,
              uint32_t camera_id, const std::string& name, int num_points2D) {
  w->Put(id);
  for (int k = 0; k < 4; ++k) w->Put(q[k]);
  for (int k = 0; k < 3; ++k) w->Put(t[k]);
  w->Put(camera_id).PutString(name).Put(uint64_t(num_points2D));
  for (int i = 0; i < num_points2D; ++i) w->Put(10.0 + i).Put(20.0).Put(uint64_t(i));
}

void PutPoint(BinaryWriter* w, uint64_t id, const Eigen::Vector3d& xyz, uint8_t r, uint8_t g,
              uint8_t b, int track_length) {
  w->Put(id).Put(xyz.x()).Put(xyz.y()).Put(xyz.z()).Put(r).Put(g).Put(b).Put(0.5);
  w->Put(uint64_t(track_length));
  for (int i = 0; i < track_length; ++i) w->Put(uint32_t(1)).Put(uint32_t(i));
}

// Two cameras (OPENCV, SIMPLE_RADIAL), two images, two points.
BinaryModel SmallBinaryModel() {
  BinaryModel model;
  model.cameras.Put(uint64_t(2));
  PutCamera(&model.cameras, 1, 4, 640, 480, {500, 510, 320, 240, 0.01, -0.02, 0.001, 0.002});
  PutCamera(&model.cameras, 7, 2, 100, 50, {90, 50.5, 25.5, -0.1});
  model.images.Put(uint64_t(2));
  PutImage(&model.images, 1, {1, 0, 0, 0}, {1, 2, 3}, 1, "a.jpg", 3);
  PutImage(&model.images, 2, {0, 1, 0, 0}, {0, 0, 1}, 7, "sub/b.jpg", 0);
  model.points.Put(uint64_t(2));
  PutPoint(&model.points, 1, {0.5, 1.5, 2.5}, 255, 0, 51, 2);
  PutPoint(&model.points, 9, {-1, -2, -3}, 0, 255, 0, 0);
  return model;
}

// The FormatError thrown by ReadColmapModel(folder).
FormatError ReadError(const fs::path& folder) {
  try {
    ReadColmapModel(folder.string());
  } catch (const FormatError& e) {
    return e;
  }
  ADD_FAILURE() << "no error reading " << folder;
  return FormatError("", "", "");
}

bool Contains(const FormatError& e, const std::string& text) {
  return std::string(e.what()).find(text) != std::string::npos;
}

TEST(ColmapModelTest, ReadsBinaryModel) {
  const TempDir dir;
  SmallBinaryModel().Write(dir.path());
  const CameraSet set = ReadColmapModel(dir.path().string());
  ASSERT_EQ(set.images.size(), 2u);
  const PinholeCamera& a = set.images[0].camera;
  EXPECT_EQ(a.width, 640);
  EXPECT_EQ(a.fx, 500);
  EXPECT_EQ(a.fy, 510);
  EXPECT_EQ(a.cx, 319.5);  // COLMAP's 320 is our 319.5
  EXPECT_EQ(a.cy, 239.5);
  EXPECT_EQ(a.distortion.k1, 0.01);
  EXPECT_EQ(a.distortion.p2, 0.002);
  const PinholeCamera& b = set.images[1].camera;
  EXPECT_EQ(b.width, 100);
  EXPECT_EQ(b.fx, 90);
  EXPECT_EQ(b.fy, 90);
  EXPECT_EQ(b.cx, 50);
  EXPECT_EQ(b.cy, 25);
  EXPECT_EQ(b.distortion.k1, -0.1);
  EXPECT_EQ(set.images[1].name, "sub/b.jpg");
  // No image folder exists: names resolve against the model folder.
  EXPECT_EQ(set.images[1].image_path, (dir.path() / "sub/b.jpg").string());
  EXPECT_LT(
      (set.images[0].cam_from_world * Eigen::Vector3d::Zero() - Eigen::Vector3d(1, 2, 3)).norm(),
      1e-15);
  // qvec (0, 1, 0, 0): 180 degrees about x.
  EXPECT_LT(
      (set.images[1].cam_from_world * Eigen::Vector3d(0, 1, 1) - Eigen::Vector3d(0, -1, 0)).norm(),
      1e-15);
  ASSERT_EQ(set.points3D_in_world.size(), 2u);
  EXPECT_EQ(set.points3D_in_world[0], Eigen::Vector3d(0.5, 1.5, 2.5));
  EXPECT_EQ(set.points3D_rgb[0], Eigen::Vector3f(1, 0, 0.2f));
  EXPECT_EQ(set.points3D_rgb[1], Eigen::Vector3f(0, 1, 0));
}

TEST(ColmapModelTest, PrefersBinaryOverText) {
  const TempDir dir;
  SmallBinaryModel().Write(dir.path());
  WriteText(dir.File("cameras.txt"), "1 PINHOLE 10 10 5 5 5 5\n");
  WriteText(dir.File("images.txt"), "1 1 0 0 0 0 0 0 1 text.jpg\n\n");
  WriteText(dir.File("points3D.txt"), "");
  EXPECT_EQ(ReadColmapModel(dir.path().string()).images.at(0).name, "a.jpg");
}

TEST(ColmapModelTest, ReadsHandWrittenTextModel) {
  const TempDir dir;
  WriteText(dir.File("cameras.txt"),
            "# Camera list with one line of data per camera:\n"
            "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n"
            "1 SIMPLE_PINHOLE 200 100 150 100.5 50.5\n"
            "2 RADIAL 200 100 150 100 50 0.1 -0.05\r\n"
            "\n"
            "3 PINHOLE 200 100 150 160 100 50\n");
  WriteText(dir.File("images.txt"),
            "# Image list with two lines of data per image:\n"
            "1 1 0 0 0 0.5 0 0 1 first image.png\n"
            "10.5 20.5 -1 30 40 7\n"
            "2 0.7071067811865476 0 0.7071067811865476 0 0 0 2 2 second.png\n"
            "\n"
            "3 1 0 0 0 0 0 0 3 third.png\n");  // last points line missing
  WriteText(dir.File("points3D.txt"),
            "# 3D point list\n"
            "1 0.5 0.25 3 10 20 30 0.8 1 0 2 0\n"
            "2 1 2 3 0 0 0 0\n");
  const CameraSet set = ReadColmapModel(dir.path().string());
  ASSERT_EQ(set.images.size(), 3u);
  EXPECT_EQ(set.images[0].name, "first image.png");
  EXPECT_EQ(set.images[0].camera.cx, 100);
  EXPECT_EQ(set.images[0].camera.fy, 150);
  EXPECT_EQ(set.images[1].camera.distortion.k2, -0.05);
  EXPECT_EQ(set.images[2].camera.fy, 160);
  EXPECT_EQ(set.images[2].name, "third.png");
  ASSERT_EQ(set.points3D_in_world.size(), 2u);
  EXPECT_EQ(set.points3D_in_world[1], Eigen::Vector3d(1, 2, 3));
  EXPECT_NEAR(set.points3D_rgb[0].y(), 20 / 255.0, 1e-7);
}

TEST(ColmapModelTest, TextWriterRoundTrips) {
  const TempDir dir;
  CameraSet set;
  PinholeCamera pinhole;
  pinhole.width = 640;
  pinhole.height = 480;
  pinhole.fx = 500.123456789012;
  pinhole.fy = 501;
  pinhole.cx = 319.25;
  pinhole.cy = 240.75;
  PinholeCamera opencv = pinhole;
  opencv.distortion = {0.01, -0.02, 0.001, -0.002, 0};
  PinholeCamera full = opencv;
  full.distortion.k3 = 0.005;
  const Rigid3d pose(Eigen::Quaterniond(0.9, 0.1, -0.3, 0.2), Eigen::Vector3d(0.1, -2, 3.5));
  set.images = {{"a.jpg", "", pinhole, pose},
                {"b.jpg", "", opencv, pose.Inverse()},
                {"c.jpg", "", pinhole, Rigid3d()},
                {"d.jpg", "", full, pose}};
  set.points3D_in_world = {{1, 2, 3}, {-0.5, 0.25, 8}};
  set.points3D_rgb = {{1, 0, 0.5f}, {0, 1, 0}};
  const fs::path folder = dir.path() / "model";
  WriteColmapModelText(folder.string(), set);

  // a and c share a camera.
  const std::string cameras = test::ReadText((folder / "cameras.txt").string());
  EXPECT_NE(cameras.find("1 PINHOLE 640 480 500.123456789012 501 319.75 241.25\n"),
            std::string::npos)
      << cameras;
  EXPECT_NE(cameras.find("2 OPENCV"), std::string::npos);
  EXPECT_NE(
      cameras.find("3 FULL_OPENCV 640 480 500.123456789012 501 319.75 241.25 0.01 -0.02 0.001 "
                   "-0.002 0.005 0 0 0\n"),
      std::string::npos)
      << cameras;
  EXPECT_EQ(cameras.find("4 "), std::string::npos);

  const CameraSet read = ReadColmapModel(folder.string());
  ASSERT_EQ(read.images.size(), set.images.size());
  for (std::size_t i = 0; i < set.images.size(); ++i) {
    const PinholeCamera &w = set.images[i].camera, &r = read.images[i].camera;
    EXPECT_EQ(read.images[i].name, set.images[i].name);
    EXPECT_EQ(r.width, w.width);
    EXPECT_EQ(r.fx, w.fx);
    EXPECT_EQ(r.cx, w.cx);
    EXPECT_EQ(r.cy, w.cy);
    EXPECT_EQ(r.distortion.k1, w.distortion.k1);
    EXPECT_EQ(r.distortion.p2, w.distortion.p2);
    EXPECT_EQ(r.distortion.k3, w.distortion.k3);
    EXPECT_TRUE(read.images[i].cam_from_world.ToMatrix4().isApprox(
        set.images[i].cam_from_world.ToMatrix4(), 1e-15));
  }
  ASSERT_EQ(read.points3D_in_world.size(), 2u);
  EXPECT_EQ(read.points3D_in_world[1], set.points3D_in_world[1]);
  EXPECT_NEAR(read.points3D_rgb[0].z(), 128 / 255.0, 1e-7);
}

// OPENCV_FISHEYE and FULL_OPENCV with the rational terms, written as text
// and read back.
TEST(ColmapModelTest, TextWriterRoundTripsFisheyeAndRationalCameras) {
  const TempDir dir;
  PinholeCamera fisheye;
  fisheye.width = 640;
  fisheye.height = 480;
  fisheye.fx = 210.5;
  fisheye.fy = 209.25;
  fisheye.cx = 318.5;
  fisheye.cy = 240.25;
  fisheye.distortion = {0.03, -0.01, 0, 0, 0.004, -0.0008};
  fisheye.distortion.model = DistortionModel::kFisheye;
  PinholeCamera rational = fisheye;
  rational.distortion = {0.9, -0.05, 0.0012, -0.0009, 0, 1.2, 0.15, 0.01};
  CameraSet set;
  set.images = {{"a.jpg", "", fisheye, Rigid3d()}, {"b.jpg", "", rational, Rigid3d()}};
  const fs::path folder = dir.path() / "model";
  WriteColmapModelText(folder.string(), set);
  const std::string cameras = test::ReadText((folder / "cameras.txt").string());
  EXPECT_NE(cameras.find("1 OPENCV_FISHEYE 640 480 210.5 209.25 319 240.75 0.03 -0.01 0.004 -8e-04\n"),
            std::string::npos)
      << cameras;
  EXPECT_NE(cameras.find("2 FULL_OPENCV 640 480 210.5 209.25 319 240.75 0.9 -0.05 0.0012 -9e-04 0 1.2 0.15 0.01\n"),
            std::string::npos)
      << cameras;
  const CameraSet read = ReadColmapModel(folder.string());
  ASSERT_EQ(read.images.size(), 2u);
  for (std::size_t i = 0; i < 2; ++i) {
    const PinholeCamera &w = set.images[i].camera, &r = read.images[i].camera;
    EXPECT_EQ(r.distortion, w.distortion) << i;
    EXPECT_EQ(r.fx, w.fx);
    EXPECT_EQ(r.cx, w.cx);
    EXPECT_EQ(r.cy, w.cy);
  }
}

// The same two models in a binary model, COLMAP's parameter order.
TEST(ColmapModelTest, ReadsBinaryFisheyeAndRationalCameras) {
  const TempDir dir;
  BinaryModel model = SmallBinaryModel();
  model.cameras = BinaryWriter();
  model.cameras.Put(uint64_t(2));
  PutCamera(&model.cameras, 1, 5, 640, 480, {210, 209, 320, 240, 0.03, -0.01, 0.004, -0.0008});
  PutCamera(&model.cameras, 7, 6, 100, 50, {90, 91, 50, 25, 0.9, -0.05, 0.0012, -0.0009, 0.02, 1.2, 0.15, 0.01});
  model.Write(dir.path());
  const CameraSet set = ReadColmapModel(dir.path().string());
  ASSERT_EQ(set.images.size(), 2u);
  const PinholeCamera& fisheye = set.images[0].camera;
  EXPECT_TRUE(fisheye.distortion.IsFisheye());
  EXPECT_EQ(fisheye.fy, 209);
  EXPECT_EQ(fisheye.cx, 319.5);
  Distortion expected{0.03, -0.01, 0, 0, 0.004, -0.0008};
  expected.model = DistortionModel::kFisheye;
  EXPECT_EQ(fisheye.distortion, expected);
  const PinholeCamera& rational = set.images[1].camera;
  EXPECT_EQ(rational.distortion, (Distortion{0.9, -0.05, 0.0012, -0.0009, 0.02, 1.2, 0.15, 0.01}));
  EXPECT_EQ(rational.cy, 24.5);

  // Written as text, read back.
  WriteColmapModelText((dir.path() / "text").string(), set);
  const CameraSet text = ReadColmapModel((dir.path() / "text").string());
  EXPECT_EQ(text.images[0].camera.distortion, fisheye.distortion);
  EXPECT_EQ(text.images[1].camera.distortion, rational.distortion);

  // A binary camera whose parameters run past the end of the file.
  model.cameras = BinaryWriter();
  model.cameras.Put(uint64_t(1));
  PutCamera(&model.cameras, 1, 5, 640, 480, {210, 209, 320, 240, 0.03, -0.01, 0.004});
  model.Write(dir.path());
  const FormatError e = ReadError(dir.path());
  EXPECT_EQ(e.field(), "camera record 0");
  EXPECT_TRUE(Contains(e, "file truncated while reading PARAMS")) << e.what();
}

TEST(ColmapModelTest, WriterRejectsBadInput) {
  const TempDir dir;
  CameraSet set;
  PinholeCamera camera;
  camera.width = camera.height = 10;
  camera.fx = camera.fy = 10;
  set.images = {{"", "", camera, Rigid3d()}};
  EXPECT_THROW(WriteColmapModelText(dir.path().string(), set), std::invalid_argument);
  set.images = {{"a.png", "", PinholeCamera(), Rigid3d()}};
  EXPECT_THROW(WriteColmapModelText(dir.path().string(), set), std::invalid_argument);
  set.images.clear();
  set.points3D_in_world = {{0, 0, 0}};
  set.points3D_rgb = {{0, 0, 0}, {1, 1, 1}};
  EXPECT_THROW(WriteColmapModelText(dir.path().string(), set), std::invalid_argument);
}

TEST(ColmapModelTest, FindsImagesNextToTheSparseFolder) {
  const TempDir dir;
  SmallBinaryModel().Write(dir.path() / "sparse" / "0");
  WriteText(dir.File("images/a.jpg"), "");
  const CameraSet set = ReadColmapModel((dir.path() / "sparse" / "0").string());
  EXPECT_EQ(set.images[0].image_path, (dir.path() / "images" / "a.jpg").string());
  EXPECT_EQ(set.images[1].image_path, (dir.path() / "images" / "sub/b.jpg").string());
}

TEST(ColmapModelTest, PointsFileIsOptional) {
  const TempDir dir;
  SmallBinaryModel().Write(dir.path());
  fs::remove(dir.path() / "points3D.bin");
  const CameraSet set = ReadColmapModel(dir.path().string());
  EXPECT_EQ(set.images.size(), 2u);
  EXPECT_TRUE(set.points3D_in_world.empty());
}

TEST(ColmapModelTest, TruncatedBinaryNamesFileAndRecord) {
  const TempDir dir;
  const BinaryModel model = SmallBinaryModel();
  model.Write(dir.path());
  const std::string images = (dir.path() / "images.bin").string();
  WriteText(images, model.images.Bytes(5));
  const FormatError e = ReadError(dir.path());
  EXPECT_EQ(e.file(), images);
  EXPECT_EQ(e.field(), "image record 1");
  EXPECT_TRUE(Contains(e, "truncated")) << e.what();

  WriteText(images, model.images.Bytes());
  const std::string cameras = (dir.path() / "cameras.bin").string();
  WriteText(cameras, model.cameras.Bytes(model.cameras.Bytes().size() - 3));
  const FormatError header = ReadError(dir.path());
  EXPECT_EQ(header.file(), cameras);
  EXPECT_EQ(header.field(), "header");
}

TEST(ColmapModelTest, AbsurdCountsFailBeforeAllocating) {
  const TempDir dir;
  BinaryModel model = SmallBinaryModel();
  model.cameras = BinaryWriter();
  model.cameras.Put(uint64_t(1) << 60);
  model.Write(dir.path());
  const FormatError cameras = ReadError(dir.path());
  EXPECT_TRUE(Contains(cameras, "number of cameras is 1152921504606846976")) << cameras.what();

  // One image claiming 2^62 2D points.
  model = SmallBinaryModel();
  model.images = BinaryWriter();
  model.images.Put(uint64_t(1)).Put(uint32_t(1));
  for (int k = 0; k < 7; ++k) model.images.Put(k == 0 ? 1.0 : 0.0);
  model.images.Put(uint32_t(1)).PutString("a.jpg").Put(uint64_t(1) << 62);
  model.Write(dir.path());
  const FormatError points2D = ReadError(dir.path());
  EXPECT_EQ(points2D.field(), "image record 0");
  EXPECT_TRUE(Contains(points2D, "number of 2D points")) << points2D.what();

  // One point with a track of 2^61 elements.
  model = SmallBinaryModel();
  model.points = BinaryWriter();
  model.points.Put(uint64_t(1)).Put(uint64_t(1)).Put(0.0).Put(0.0).Put(0.0);
  model.points.Put(uint8_t(0)).Put(uint8_t(0)).Put(uint8_t(0)).Put(0.0).Put(uint64_t(1) << 61);
  model.Write(dir.path());
  const FormatError track = ReadError(dir.path());
  EXPECT_EQ(track.field(), "point record 0");
  EXPECT_TRUE(Contains(track, "track length")) << track.what();
}

TEST(ColmapModelTest, BinaryModelErrors) {
  const TempDir dir;
  BinaryModel model = SmallBinaryModel();
  model.cameras = BinaryWriter();
  model.cameras.Put(uint64_t(1));
  PutCamera(&model.cameras, 1, 99, 10, 10, {});
  model.Write(dir.path());
  EXPECT_TRUE(Contains(ReadError(dir.path()), "unknown camera model id 99"));

  model.cameras = BinaryWriter();
  model.cameras.Put(uint64_t(1));
  PutCamera(&model.cameras, 1, 10, 10, 10, {1, 1, 1, 1, 0, 0, 0, 0, 0, 0, 0, 0});
  model.Write(dir.path());
  const FormatError fisheye = ReadError(dir.path());
  EXPECT_EQ(fisheye.field(), "camera record 0");
  EXPECT_TRUE(Contains(fisheye, "THIN_PRISM_FISHEYE is not supported")) << fisheye.what();

  model = SmallBinaryModel();
  model.images = BinaryWriter();
  model.images.Put(uint64_t(1));
  PutImage(&model.images, 1, {1, 0, 0, 0}, {0, 0, 0}, 42, "orphan.jpg", 0);
  model.Write(dir.path());
  const FormatError orphan = ReadError(dir.path());
  EXPECT_EQ(orphan.field(), "image record 0 (orphan.jpg)");
  EXPECT_TRUE(Contains(orphan, "CAMERA_ID 42")) << orphan.what();

  model = SmallBinaryModel();
  model.images = BinaryWriter();
  model.images.Put(uint64_t(1));
  PutImage(&model.images, 1, {0, 0, 0, 0}, {0, 0, 0}, 1, "zero.jpg", 0);
  model.Write(dir.path());
  EXPECT_TRUE(Contains(ReadError(dir.path()), "qvec is zero"));

  model = SmallBinaryModel();
  model.points.Put(uint8_t(1));
  model.Write(dir.path());
  EXPECT_TRUE(Contains(ReadError(dir.path()), "1 unexpected trailing bytes"));
}

TEST(ColmapModelTest, TextModelErrors) {
  const TempDir dir;
  const std::string cameras = dir.File("cameras.txt");
  WriteText(dir.File("images.txt"), "1 1 0 0 0 0 0 0 1 a.jpg\n\n");

  WriteText(cameras, "# comment\n1 EQUIRECTANGULAR 10 10 1 2 3\n");
  FormatError e = ReadError(dir.path());
  EXPECT_EQ(e.file(), cameras);
  EXPECT_EQ(e.field(), "line 2");
  EXPECT_TRUE(Contains(e, "unknown camera model \"EQUIRECTANGULAR\"")) << e.what();

  WriteText(cameras, "1 FOV 10 10 1 2 3 4 5\n");
  EXPECT_TRUE(Contains(ReadError(dir.path()), "FOV is not supported"));

  WriteText(cameras, "1 PINHOLE 10 10 5 5 5\n");
  EXPECT_TRUE(Contains(ReadError(dir.path()), "PINHOLE takes 4 parameters, got 3"));

  WriteText(cameras, "1 PINHOLE 10 10 5 5.5.5 5 5\n");
  e = ReadError(dir.path());
  EXPECT_TRUE(Contains(e, "parameter \"5.5.5\" is not a finite number")) << e.what();

  WriteText(cameras, "1 PINHOLE 10 10 nan 5 5 5\n");
  EXPECT_TRUE(Contains(ReadError(dir.path()), "\"nan\" is not a finite number"));

  WriteText(cameras, "1 PINHOLE -10 10 5 5 5 5\n");
  EXPECT_TRUE(Contains(ReadError(dir.path()), "WIDTH \"-10\""));

  WriteText(cameras, "1 PINHOLE 10 10 -5 5 5 5\n");
  EXPECT_TRUE(Contains(ReadError(dir.path()), "fx is -5"));

  WriteText(cameras, "1 FULL_OPENCV 10 10 5 5 5 5 0 0 0 0 0 0.1 0\n");
  EXPECT_TRUE(Contains(ReadError(dir.path()), "FULL_OPENCV takes 12 parameters, got 11"));

  WriteText(cameras, "1 OPENCV_FISHEYE 10 10 5 5 5 5 0.1 0 0\n");
  EXPECT_TRUE(Contains(ReadError(dir.path()), "OPENCV_FISHEYE takes 8 parameters, got 7"));

  WriteText(cameras, "1 OPENCV_FISHEYE 10 10 5 5 5 5 0.1 0 0 0 0\n");
  EXPECT_TRUE(Contains(ReadError(dir.path()), "OPENCV_FISHEYE takes 8 parameters, got 9"));

  WriteText(cameras, "1 OPENCV_FISHEYE 10 10 5 5 5 5 0.1 inf 0 0\n");
  EXPECT_TRUE(Contains(ReadError(dir.path()), "\"inf\" is not a finite number"));

  WriteText(cameras, "1 PINHOLE 10 10 5 5 5 5\n1 PINHOLE 10 10 5 5 5 5\n");
  EXPECT_TRUE(Contains(ReadError(dir.path()), "duplicate CAMERA_ID 1"));

  WriteText(cameras, "1 PINHOLE 10 10 5 5 5 5\n");
  const std::string images = dir.File("images.txt");
  WriteText(images, "1 1 0 0 0 0 0 x 1 a.jpg\n\n");
  e = ReadError(dir.path());
  EXPECT_EQ(e.file(), images);
  EXPECT_TRUE(Contains(e, "TZ \"x\" is not a finite number")) << e.what();

  WriteText(images, "1 1 0 0 0 0 0 0 1\n\n");
  EXPECT_TRUE(Contains(ReadError(dir.path()), "expected IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID"));

  WriteText(images, "1 1 0 0 0 0 0 0 1 a.jpg\n1 2\n");
  e = ReadError(dir.path());
  EXPECT_EQ(e.field(), "line 2");
  EXPECT_TRUE(Contains(e, "multiple of 3")) << e.what();

  WriteText(images, "1 1 0 0 0 0 0 0 1 a.jpg\n1 2 3.5\n");
  EXPECT_TRUE(Contains(ReadError(dir.path()), "POINT3D_ID \"3.5\""));

  WriteText(images, "1 1 0 0 0 0 0 0 1 a.jpg\n\n");
  WriteText(dir.File("points3D.txt"), "1 0 0 0 256 0 0 0\n");
  EXPECT_TRUE(Contains(ReadError(dir.path()), "colour 256 is above 255"));
  WriteText(dir.File("points3D.txt"), "1 0 0 0 255 0 0 0 1\n");
  EXPECT_TRUE(Contains(ReadError(dir.path()), "pairs"));
}

TEST(ColmapModelTest, MissingFilesAreNamed) {
  const TempDir dir;
  EXPECT_TRUE(Contains(ReadError(dir.path()), "cameras.{bin,txt}"));
  WriteText(dir.File("cameras.txt"), "");
  EXPECT_TRUE(Contains(ReadError(dir.path()), "images.{bin,txt}: file: not found"));
  EXPECT_TRUE(Contains(ReadError(dir.path() / "nope"), "is not a folder"));
}

// ---------------------------------------------------------------------------
// ReadCameraSet dispatch.

TEST(ReadCameraSetTest, DispatchesOnWhatThePathIs) {
  const TempDir dir;
  SmallBinaryModel().Write(dir.path() / "project" / "sparse" / "0");
  SmallBinaryModel().Write(dir.path() / "sparse_only" / "0");
  SmallBinaryModel().Write(dir.path() / "model");
  for (const char* path : {"project", "sparse_only", "model", "model/"}) {
    EXPECT_EQ(ReadCameraSet((dir.path() / path).string()).images.size(), 2u) << path;
  }
  const std::string json = R"({"fl_x": 5, "w": 10, "h": 10, "frames": [
      {"file_path": "a.png", "transform_matrix": [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]}]})";
  WriteText(dir.File("nerf/transforms.json"), json);
  WriteText(dir.File("nerf/transforms_test.json"), json);
  EXPECT_EQ(ReadCameraSet(dir.File("nerf/transforms_test.json")).images.size(), 1u);
  EXPECT_EQ(ReadCameraSet((dir.path() / "nerf").string()).images.size(), 1u);

  EXPECT_THROW(ReadCameraSet((dir.path() / "missing").string()), FormatError);
  WriteText(dir.File("empty/readme.txt"), "");
  EXPECT_THROW(ReadCameraSet((dir.path() / "empty").string()), FormatError);
  EXPECT_THROW(ReadCameraSet(dir.File("empty/readme.txt")), FormatError);
}

}  // namespace
}  // namespace ugs
