#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

#include "test_util.h"
#include "ugs/formats/camera_set.h"
#include "ugs/formats/error.h"

namespace ugs {
namespace {

namespace fs = std::filesystem;
using test::TempDir;
using test::WriteText;

// Two frames with instant-ngp's top-level intrinsics; the first camera sits at
// (1, 2, 3) looking down world -z (OpenGL axes, identity rotation).
constexpr const char* kTwoFrames = R"({
  "fl_x": 500, "fl_y": 510, "cx": 320.5, "cy": 240.25, "w": 640, "h": 480,
  "k1": 0.01, "k2": -0.02, "p1": 0.001, "p2": -0.002, "aabb_scale": 16,
  "frames": [
    {"file_path": "images/a.jpg",
     "transform_matrix": [[1, 0, 0, 1], [0, 1, 0, 2], [0, 0, 1, 3], [0, 0, 0, 1]]},
    {"file_path": "./images/b.png", "sharpness": 12.5,
     "transform_matrix": [[0, 0, 1, 0], [0, 1, 0, 0], [-1, 0, 0, 0], [0, 0, 0, 1]]}
  ]
})";

// The FormatError thrown by ReadTransformsJson on a file holding text.
FormatError ReadError(const TempDir& dir, const std::string& text) {
  const std::string path = dir.File("transforms.json");
  WriteText(path, text);
  try {
    ReadTransformsJson(path);
  } catch (const FormatError& e) {
    return e;
  }
  ADD_FAILURE() << "no error for " << text;
  return FormatError("", "", "");
}

// A one-frame file with the given top-level entries before "frames".
std::string OneFrame(const std::string& intrinsics,
                     const std::string& matrix = "[[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]") {
  return "{" + intrinsics + R"(, "frames": [{"file_path": "x.png", "transform_matrix": )" + matrix +
         "}]}";
}

TEST(TransformsJsonTest, ReadsGlobalIntrinsicsAndConvertsPixelCentres) {
  const TempDir dir;
  const std::string path = dir.File("transforms.json");
  WriteText(path, kTwoFrames);
  const CameraSet set = ReadTransformsJson(path);
  ASSERT_EQ(set.images.size(), 2u);
  EXPECT_TRUE(set.points3D_in_world.empty());
  for (const PosedImage& image : set.images) {
    const PinholeCamera& camera = image.camera;
    EXPECT_EQ(camera.width, 640);
    EXPECT_EQ(camera.height, 480);
    EXPECT_EQ(camera.fx, 500);
    EXPECT_EQ(camera.fy, 510);
    EXPECT_EQ(camera.cx, 320.0);  // 320.5 in the i + 0.5 convention
    EXPECT_EQ(camera.cy, 239.75);
    EXPECT_EQ(camera.distortion.k1, 0.01);
    EXPECT_EQ(camera.distortion.k2, -0.02);
    EXPECT_EQ(camera.distortion.p1, 0.001);
    EXPECT_EQ(camera.distortion.p2, -0.002);
    EXPECT_EQ(camera.distortion.k3, 0);
  }
  EXPECT_EQ(set.images[0].name, "images/a.jpg");
  EXPECT_EQ(set.images[0].image_path, (dir.path() / "images/a.jpg").string());
  EXPECT_EQ(set.images[1].name, "./images/b.png");
  EXPECT_EQ(set.images[1].image_path, (dir.path() / "images/b.png").string());

  const Rigid3d& first = set.images[0].cam_from_world;
  EXPECT_LT((CameraCentreInWorld(first) - Eigen::Vector3d(1, 2, 3)).norm(), 1e-15);
  EXPECT_LT((first * Eigen::Vector3d(1, 2, 0) - Eigen::Vector3d(0, 0, 3)).norm(), 1e-15);
  // Second camera: its OpenGL z axis is world +x, so it looks down world -x.
  const Rigid3d& second = set.images[1].cam_from_world;
  EXPECT_LT((second * Eigen::Vector3d(-4, 0, 0) - Eigen::Vector3d(0, 0, 4)).norm(), 1e-12);
}

TEST(TransformsJsonTest, PerFrameIntrinsicsOverrideGlobalOnes) {
  const TempDir dir;
  const std::string path = dir.File("transforms.json");
  WriteText(path, R"({"w": 100, "h": 80, "fl_x": 90, "k1": 0.1,
    "frames": [
      {"file_path": "a.png", "transform_matrix": [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]},
      {"file_path": "b.png", "fl_x": 120, "fl_y": 121, "cx": 40, "cy": 30, "w": 90, "h": 70,
       "k1": 0, "k3": 0.5,
       "transform_matrix": [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]}]})");
  const CameraSet set = ReadTransformsJson(path);
  ASSERT_EQ(set.images.size(), 2u);
  const PinholeCamera& a = set.images[0].camera;
  EXPECT_EQ(a.fx, 90);
  EXPECT_EQ(a.fy, 90);    // square pixels when only fl_x is given
  EXPECT_EQ(a.cx, 49.5);  // default w / 2 in the i + 0.5 convention
  EXPECT_EQ(a.cy, 39.5);
  EXPECT_EQ(a.distortion.k1, 0.1);
  const PinholeCamera& b = set.images[1].camera;
  EXPECT_EQ(b.width, 90);
  EXPECT_EQ(b.height, 70);
  EXPECT_EQ(b.fx, 120);
  EXPECT_EQ(b.fy, 121);
  EXPECT_EQ(b.cx, 39.5);
  EXPECT_EQ(b.cy, 29.5);
  EXPECT_EQ(b.distortion.k1, 0);
  EXPECT_EQ(b.distortion.k3, 0.5);
}

TEST(TransformsJsonTest, CameraAnglesGiveFocalLengths) {
  const TempDir dir;
  const std::string path = dir.File("transforms.json");
  WriteText(path, OneFrame(R"("camera_angle_x": 0.8, "camera_angle_y": 0.6, "w": 800, "h": 600)"));
  const PinholeCamera camera = ReadTransformsJson(path).images.at(0).camera;
  EXPECT_DOUBLE_EQ(camera.fx, 400 / std::tan(0.4));
  EXPECT_DOUBLE_EQ(camera.fy, 300 / std::tan(0.3));

  // fl_x wins over camera_angle_x; a frame's angle wins over a global fl_x.
  WriteText(path, R"({"fl_x": 700, "camera_angle_x": 0.8, "w": 800, "h": 600, "frames": [
      {"file_path": "a.png", "transform_matrix": [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]},
      {"file_path": "b.png", "camera_angle_x": 1.0,
       "transform_matrix": [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]}]})");
  const CameraSet set = ReadTransformsJson(path);
  EXPECT_EQ(set.images[0].camera.fx, 700);
  EXPECT_DOUBLE_EQ(set.images[1].camera.fx, 400 / std::tan(0.5));
}

TEST(TransformsJsonTest, AddsAnExtensionOnlyWhenTheFileHasNone) {
  const TempDir dir;
  WriteText(dir.File("train/r_0.png"), "");
  WriteText(dir.File("train/r_1.jpg"), "");
  const std::string path = dir.File("transforms.json");
  WriteText(path, R"({"camera_angle_x": 0.69, "w": 800, "h": 800, "frames": [
      {"file_path": "./train/r_0", "transform_matrix": [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]},
      {"file_path": "./train/r_1", "transform_matrix": [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]},
      {"file_path": "train/r_2.exr", "transform_matrix": [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]}
    ]})");
  const CameraSet set = ReadTransformsJson(path);
  EXPECT_EQ(set.images[0].image_path, (dir.path() / "train/r_0.png").string());
  EXPECT_EQ(set.images[1].image_path, (dir.path() / "train/r_1.jpg").string());
  EXPECT_EQ(set.images[2].image_path, (dir.path() / "train/r_2.exr").string());
  EXPECT_EQ(set.images[0].name, "./train/r_0");
}

void ExpectSameSet(const CameraSet& a, const CameraSet& b) {
  ASSERT_EQ(a.images.size(), b.images.size());
  for (std::size_t i = 0; i < a.images.size(); ++i) {
    const PinholeCamera &ca = a.images[i].camera, &cb = b.images[i].camera;
    EXPECT_EQ(a.images[i].name, b.images[i].name);
    EXPECT_EQ(ca.width, cb.width);
    EXPECT_EQ(ca.height, cb.height);
    EXPECT_DOUBLE_EQ(ca.fx, cb.fx);
    EXPECT_DOUBLE_EQ(ca.fy, cb.fy);
    EXPECT_NEAR(ca.cx, cb.cx, 1e-12);
    EXPECT_NEAR(ca.cy, cb.cy, 1e-12);
    EXPECT_EQ(ca.distortion.k1, cb.distortion.k1);
    EXPECT_EQ(ca.distortion.k3, cb.distortion.k3);
    EXPECT_TRUE(a.images[i].cam_from_world.ToMatrix4().isApprox(
        b.images[i].cam_from_world.ToMatrix4(), 1e-12));
  }
}

TEST(TransformsJsonTest, WriterRoundTripsSharedIntrinsicsAtTopLevel) {
  const TempDir dir;
  const std::string in_path = dir.File("in/transforms.json");
  WriteText(in_path, kTwoFrames);
  const CameraSet set = ReadTransformsJson(in_path);
  const std::string out_path = dir.File("out/transforms.json");
  WriteTransformsJson(out_path, set);
  const nlohmann::json written = nlohmann::json::parse(test::ReadText(out_path));
  EXPECT_EQ(written["cx"], 320.5);
  EXPECT_EQ(written["fl_x"], 500);
  EXPECT_FALSE(written["frames"][0].contains("fl_x"));
  ExpectSameSet(ReadTransformsJson(out_path), set);
}

TEST(TransformsJsonTest, WriterWritesPerFrameIntrinsicsWhenCamerasDiffer) {
  const TempDir dir;
  const std::string in_path = dir.File("in/transforms.json");
  WriteText(in_path, kTwoFrames);
  CameraSet set = ReadTransformsJson(in_path);
  set.images[1].camera = set.images[1].camera.Scaled(320);
  set.images[1].camera.distortion.k3 = 0.003;
  const std::string out_path = dir.File("out/transforms.json");
  WriteTransformsJson(out_path, set);
  const nlohmann::json written = nlohmann::json::parse(test::ReadText(out_path));
  EXPECT_FALSE(written.contains("fl_x"));
  EXPECT_EQ(written["frames"][1]["w"], 320);
  ExpectSameSet(ReadTransformsJson(out_path), set);
}

// nerfstudio's fisheye frames: camera_model OPENCV_FISHEYE with k1..k4, per
// frame beside pinhole ones.
TEST(TransformsJsonTest, ReadsAndWritesNerfstudioFisheyeFrames) {
  const TempDir dir;
  const std::string in_path = dir.File("in/transforms.json");
  WriteText(in_path, R"({"w": 640, "h": 480, "fl_x": 210, "fl_y": 209, "cx": 320, "cy": 240,
    "frames": [
      {"file_path": "a.png", "camera_model": "OPENCV_FISHEYE",
       "k1": 0.03, "k2": -0.01, "k3": 0.004, "k4": -0.0008,
       "transform_matrix": [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]},
      {"file_path": "b.png", "camera_model": "FULL_OPENCV", "k1": 0.9, "k2": -0.05, "p1": 0.0012,
       "k4": 1.2, "k5": 0.15, "k6": 0.01,
       "transform_matrix": [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]},
      {"file_path": "c.png", "k1": 0.1, "k3": 0.2,
       "transform_matrix": [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]}
    ]})");
  const CameraSet set = ReadTransformsJson(in_path);
  ASSERT_EQ(set.images.size(), 3u);
  Distortion fisheye{0.03, -0.01, 0, 0, 0.004, -0.0008};
  fisheye.model = DistortionModel::kFisheye;
  EXPECT_EQ(set.images[0].camera.distortion, fisheye);
  EXPECT_EQ(set.images[0].camera.cx, 319.5);
  EXPECT_EQ(set.images[1].camera.distortion, (Distortion{0.9, -0.05, 0.0012, 0, 0, 1.2, 0.15, 0.01}));
  EXPECT_EQ(set.images[2].camera.distortion, (Distortion{0.1, 0, 0, 0, 0.2}));

  const std::string out_path = dir.File("out/transforms.json");
  WriteTransformsJson(out_path, set);
  const nlohmann::json written = nlohmann::json::parse(test::ReadText(out_path));
  EXPECT_EQ(written["frames"][0]["camera_model"], "OPENCV_FISHEYE");
  EXPECT_EQ(written["frames"][0]["k4"], -0.0008);
  EXPECT_FALSE(written["frames"][0].contains("p1"));
  EXPECT_EQ(written["frames"][1]["camera_model"], "FULL_OPENCV");
  EXPECT_EQ(written["frames"][1]["k6"], 0.01);
  EXPECT_FALSE(written["frames"][2].contains("camera_model"));  // the original 5 coefficients
  EXPECT_FALSE(written["frames"][2].contains("k4"));
  const CameraSet read = ReadTransformsJson(out_path);
  ExpectSameSet(read, set);
  for (std::size_t i = 0; i < 3; ++i) EXPECT_EQ(read.images[i].camera.distortion, set.images[i].camera.distortion);

  // A shared fisheye camera goes to the top level with its model.
  CameraSet shared = set;
  shared.images[1].camera = shared.images[2].camera = shared.images[0].camera;
  WriteTransformsJson(out_path, shared);
  const nlohmann::json top = nlohmann::json::parse(test::ReadText(out_path));
  EXPECT_EQ(top["camera_model"], "OPENCV_FISHEYE");
  EXPECT_EQ(ReadTransformsJson(out_path).images[2].camera.distortion, fisheye);
}

TEST(TransformsJsonTest, FisheyeFramesRefuseTangentialAndRationalTerms) {
  const TempDir dir;
  for (const char* key : {"p1", "p2", "k5", "k6"}) {
    SCOPED_TRACE(key);
    const FormatError e = ReadError(
        dir, R"({"w": 10, "h": 10, "fl_x": 5, "frames": [{"file_path": "x.png", "camera_model": "OPENCV_FISHEYE", ")" +
                 std::string(key) + R"(": 0.5, "transform_matrix": [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]}]})");
    EXPECT_EQ(e.file(), dir.File("transforms.json"));
    EXPECT_EQ(e.field(), std::string("frames[0].") + key);
    EXPECT_NE(std::string(e.what()).find("OPENCV_FISHEYE takes k1, k2, k3, k4 only (must be absent or 0) (value: 0.5)"),
              std::string::npos)
        << e.what();
  }
  // Zeros, as some writers put them, are fine.
  const std::string path = dir.File("transforms.json");
  WriteText(path, OneFrame(R"("w": 10, "h": 10, "fl_x": 5, "camera_model": "OPENCV_FISHEYE", "p1": 0, "p2": 0)"));
  EXPECT_TRUE(ReadTransformsJson(path).images[0].camera.distortion.IsFisheye());
  const FormatError e = ReadError(dir, OneFrame(R"("w": 10, "h": 10, "fl_x": 5, "camera_model": "OPENCV_FISHEYE", "k4": "x")"));
  EXPECT_EQ(e.field(), "k4");
}

TEST(TransformsJsonTest, WriterRejectsInvalidCameras) {
  const TempDir dir;
  CameraSet set;
  set.images.push_back({"a.png", "", PinholeCamera(), Rigid3d()});
  EXPECT_THROW(WriteTransformsJson(dir.File("t.json"), set), std::invalid_argument);
}

TEST(TransformsJsonTest, ErrorsNameFileJsonPathAndValue) {
  const TempDir dir;
  const std::string file = (dir.path() / "transforms.json").string();
  {
    const FormatError e = ReadError(dir, R"({"w": 10, "h": 10, "fl_x": 5})");
    EXPECT_EQ(e.file(), file);
    EXPECT_EQ(e.field(), "(root)");
    EXPECT_NE(std::string(e.what()).find("missing key \"frames\""), std::string::npos);
  }
  {
    const FormatError e =
        ReadError(dir, OneFrame(R"("w": 10, "h": 10, "fl_x": 5)",
                                R"([[1,0,0,0],[0,1,0,0],[0,"x",1,0],[0,0,0,1]])"));
    EXPECT_EQ(e.field(), "frames[0].transform_matrix[2][1]");
    EXPECT_NE(std::string(e.what()).find("expected a number (value: \"x\")"), std::string::npos)
        << e.what();
  }
  {
    const FormatError e =
        ReadError(dir, OneFrame(R"("w": 10, "h": 10, "fl_x": 5)",
                                R"([[1,0,0,0],[0,1,0,0],[0,0,1,1e999],[0,0,0,1]])"));
    // nlohmann refuses numbers beyond double range while parsing.
    EXPECT_EQ(e.field(), "json");
    EXPECT_NE(std::string(e.what()).find("1e999"), std::string::npos) << e.what();
  }
  {
    const FormatError e = ReadError(dir, OneFrame(R"("w": 10, "h": 10, "fl_x": 5)",
                                                  R"([[2,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]])"));
    EXPECT_EQ(e.field(), "frames[0].transform_matrix");
    EXPECT_NE(std::string(e.what()).find("not orthonormal"), std::string::npos) << e.what();
  }
  {
    const FormatError e =
        ReadError(dir, OneFrame(R"("w": 10, "h": 10, "fl_x": 5)", R"([[1,0,0],[0,1,0],[0,0,1]])"));
    EXPECT_EQ(e.field(), "frames[0].transform_matrix");
    EXPECT_NE(std::string(e.what()).find("expected 4 rows"), std::string::npos) << e.what();
  }
  {
    const FormatError e = ReadError(dir, OneFrame(R"("h": 10, "fl_x": 5)"));
    EXPECT_EQ(e.field(), "frames[0]");
    EXPECT_NE(std::string(e.what()).find("\"w\""), std::string::npos) << e.what();
  }
  {
    const FormatError e = ReadError(dir, OneFrame(R"("w": "640", "h": 10, "fl_x": 5)"));
    EXPECT_EQ(e.field(), "w");
    EXPECT_NE(std::string(e.what()).find("value: \"640\""), std::string::npos) << e.what();
  }
  {
    const FormatError e = ReadError(dir, OneFrame(R"("w": 64.5, "h": 10, "fl_x": 5)"));
    EXPECT_NE(std::string(e.what()).find("integer"), std::string::npos) << e.what();
  }
  {
    const FormatError e = ReadError(dir, OneFrame(R"("w": 10, "h": 10)"));
    EXPECT_NE(std::string(e.what()).find("no focal length"), std::string::npos) << e.what();
  }
  {
    const FormatError e = ReadError(dir, OneFrame(R"("w": 10, "h": 10, "fl_x": -5)"));
    EXPECT_EQ(e.field(), "fl_x");
  }
  {
    const FormatError e = ReadError(
        dir, OneFrame(R"("w": 10, "h": 10, "fl_x": 5, "camera_model": "EQUIRECTANGULAR")"));
    EXPECT_EQ(e.field(), "camera_model");
    EXPECT_NE(std::string(e.what()).find("EQUIRECTANGULAR"), std::string::npos) << e.what();
  }
  {
    const FormatError e =
        ReadError(dir, R"({"w": 10, "h": 10, "fl_x": 5, "frames": [{"file_path": 3}]})");
    EXPECT_EQ(e.file(), file);
    EXPECT_EQ(e.field(), "frames[0].file_path");
  }
  {
    const FormatError e = ReadError(dir, R"({"frames": [)");
    EXPECT_EQ(e.field(), "json");
  }
  EXPECT_THROW(ReadTransformsJson((dir.path() / "missing.json").string()), FormatError);
}

// ---------------------------------------------------------------------------
// The real fox set.

fs::path FoxTransforms() { return test::SharedDataDir() / "fox" / "transforms.json"; }

TEST(TransformsJsonFoxTest, LoadsTheDocumentedCameras) {
  if (!fs::exists(FoxTransforms())) {
    GTEST_SKIP() << "real data absent: " << FoxTransforms() << " (set UGS_SHARED_DATA)";
  }
  const CameraSet set = ReadTransformsJson(FoxTransforms().string());
  ASSERT_EQ(set.images.size(), 67u);
  for (const PosedImage& image : set.images) {
    const PinholeCamera& camera = image.camera;
    EXPECT_EQ(camera.width, 1080);
    EXPECT_EQ(camera.height, 1920);
    EXPECT_EQ(camera.fx, 1375.52);
    EXPECT_EQ(camera.fy, 1374.49);
    EXPECT_NEAR(camera.cx, 554.058, 1e-9);  // 554.558 in the file
    EXPECT_NEAR(camera.cy, 964.768, 1e-9);  // 965.268 in the file
    EXPECT_EQ(camera.distortion.k1, 0.0578421);
    EXPECT_EQ(camera.distortion.k2, -0.0805099);
    EXPECT_EQ(camera.distortion.p1, -0.000980296);
    EXPECT_EQ(camera.distortion.p2, 0.00015575);
    EXPECT_EQ(camera.distortion.k3, 0);
    EXPECT_TRUE(fs::exists(image.image_path)) << image.image_path;
  }
  EXPECT_EQ(set.images.front().name, "images/0001.jpg");
}

// The fox was filmed all around: every optical axis should pass near one
// point, in front of every camera. The least-squares point closest to all
// axes solves sum_i (I - d_i d_i^T) (x - c_i) = 0.
TEST(TransformsJsonFoxTest, CamerasLookAtACommonPoint) {
  if (!fs::exists(FoxTransforms())) {
    GTEST_SKIP() << "real data absent: " << FoxTransforms() << " (set UGS_SHARED_DATA)";
  }
  const CameraSet set = ReadTransformsJson(FoxTransforms().string());
  Eigen::Matrix3d a = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  for (const PosedImage& image : set.images) {
    const Eigen::Vector3d centre = CameraCentreInWorld(image.cam_from_world);
    const Eigen::Vector3d axis =
        image.cam_from_world.rotation.conjugate() * Eigen::Vector3d::UnitZ();
    const Eigen::Matrix3d projector = Eigen::Matrix3d::Identity() - axis * axis.transpose();
    a += projector;
    b += projector * centre;
  }
  const Eigen::Vector3d focus = a.ldlt().solve(b);
  for (const PosedImage& image : set.images) {
    const Eigen::Vector3d in_cam = image.cam_from_world * focus;
    EXPECT_GT(in_cam.z(), 0) << image.name << " has the common point behind it";
    // It should also be seen: inside the image.
    const Eigen::Vector2d pixel = image.camera.Project(in_cam);
    EXPECT_GT(pixel.x(), 0) << image.name;
    EXPECT_LT(pixel.x(), image.camera.width) << image.name;
    EXPECT_GT(pixel.y(), 0) << image.name;
    EXPECT_LT(pixel.y(), image.camera.height) << image.name;
  }
}

}  // namespace
}  // namespace ugs
