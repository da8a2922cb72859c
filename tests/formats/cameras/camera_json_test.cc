#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <string>

#include "test_util.h"
#include "ugs/formats/camera_set.h"
#include "ugs/formats/error.h"

namespace ugs {
namespace {

using test::TempDir;
using test::WriteText;

FormatError ReadError(const TempDir& dir, const std::string& text) {
  const std::string path = dir.File("CAMERA.json");
  WriteText(path, text);
  try {
    ReadCameraJson(path);
  } catch (const FormatError& e) {
    return e;
  }
  ADD_FAILURE() << "no error for " << text;
  return FormatError("", "", "");
}

constexpr const char* kPose = R"("cam_from_world": {"qvec": [1, 0, 0, 0], "tvec": [0, 0, 0]})";

TEST(CameraJsonTest, ReadsTheDocumentedSchemaWithoutConversion) {
  const TempDir dir;
  const std::string path = dir.File("CAMERA.json");
  WriteText(path, R"({"width": 1080, "height": 1920, "fx": 1375.52, "fy": 1374.49,
      "cx": 554.058, "cy": 964.768,
      "distortion": [0.0578421, -0.0805099, -0.000980296, 0.00015575, 0],
      "cam_from_world": {"qvec": [0, 0, 1, 0], "tvec": [1, 2, 3]}})");
  const CameraJson camera = ReadCameraJson(path);
  EXPECT_EQ(camera.camera.width, 1080);
  EXPECT_EQ(camera.camera.height, 1920);
  EXPECT_EQ(camera.camera.cx, 554.058);  // already the project's convention
  EXPECT_EQ(camera.camera.cy, 964.768);
  EXPECT_EQ(camera.camera.distortion.k2, -0.0805099);
  EXPECT_EQ(camera.camera.distortion.p2, 0.00015575);
  // 180 degrees about y, then t.
  EXPECT_LT((camera.cam_from_world * Eigen::Vector3d(1, 1, 1) - Eigen::Vector3d(0, 3, 2)).norm(),
            1e-15);
}

TEST(CameraJsonTest, DistortionFormsAndAbsence) {
  const TempDir dir;
  const std::string path = dir.File("CAMERA.json");
  const std::string intrinsics =
      R"("width": 4, "height": 3, "fx": 2, "fy": 2, "cx": 1.5, "cy": 1, )";
  WriteText(path, "{" + intrinsics + kPose + "}");
  EXPECT_TRUE(ReadCameraJson(path).camera.distortion.IsZero());
  WriteText(path, "{" + intrinsics + R"("distortion": [0.1, 0.2, 0.3, 0.4], )" + kPose + "}");
  EXPECT_EQ(ReadCameraJson(path).camera.distortion.p2, 0.4);
  WriteText(path, "{" + intrinsics + R"("distortion": {"k1": 0.5, "k3": 0.25}, )" + kPose + "}");
  const Distortion d = ReadCameraJson(path).camera.distortion;
  EXPECT_EQ(d.k1, 0.5);
  EXPECT_EQ(d.k2, 0);
  EXPECT_EQ(d.k3, 0.25);
}

TEST(CameraJsonTest, RationalAndFisheyeDistortionForms) {
  const TempDir dir;
  const std::string path = dir.File("CAMERA.json");
  const std::string intrinsics = R"("width": 4, "height": 3, "fx": 2, "fy": 2, "cx": 1.5, "cy": 1, )";
  WriteText(path, "{" + intrinsics + R"("distortion": [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8], )" + kPose + "}");
  Distortion d = ReadCameraJson(path).camera.distortion;
  EXPECT_EQ(d, (Distortion{0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8}));
  EXPECT_EQ(d.model, DistortionModel::kRadialTangential);

  WriteText(path, "{" + intrinsics + R"("distortion": {"k2": 0.5, "k6": 0.25}, )" + kPose + "}");
  d = ReadCameraJson(path).camera.distortion;
  EXPECT_EQ(d.k2, 0.5);
  EXPECT_EQ(d.k6, 0.25);
  EXPECT_TRUE(d.IsRational());

  WriteText(path, "{" + intrinsics +
                      R"("distortion": {"model": "fisheye", "k1": 0.1, "k2": 0.2, "k3": 0.3, "k4": 0.4}, )" +
                      kPose + "}");
  d = ReadCameraJson(path).camera.distortion;
  EXPECT_TRUE(d.IsFisheye());
  EXPECT_EQ(d.k1, 0.1);
  EXPECT_EQ(d.k4, 0.4);
  WriteText(path, "{" + intrinsics + R"("distortion": {"model": "fisheye"}, )" + kPose + "}");
  d = ReadCameraJson(path).camera.distortion;
  EXPECT_TRUE(d.IsFisheye());
  EXPECT_FALSE(d.IsZero());

  FormatError e = ReadError(dir, "{" + intrinsics + R"("distortion": {"model": "fisheye", "p1": 0.01}, )" + kPose + "}");
  EXPECT_EQ(e.file(), path);
  EXPECT_EQ(e.field(), "distortion.p1");
  EXPECT_NE(std::string(e.what()).find("k1, k2, k3, k4 only (must be absent or 0) (value: 0.01)"), std::string::npos)
      << e.what();
  e = ReadError(dir, "{" + intrinsics + R"("distortion": {"model": "kannala", "k1": 0.01}, )" + kPose + "}");
  EXPECT_EQ(e.field(), "distortion.model");
  EXPECT_NE(std::string(e.what()).find("unknown distortion model (known: \"radial-tangential\", \"fisheye\") "
                                       "(value: \"kannala\")"),
            std::string::npos)
      << e.what();
  e = ReadError(dir, "{" + intrinsics + R"("distortion": [0.1, 0.2, 0.3, 0.4, 0.5, 0.6], )" + kPose + "}");
  EXPECT_EQ(e.field(), "distortion");
  EXPECT_NE(std::string(e.what()).find("[k1, k2, p1, p2, k3, k4, k5, k6]"), std::string::npos) << e.what();
  EXPECT_NE(std::string(e.what()).find("(value: [0.1,0.2,0.3,0.4,0.5,0.6])"), std::string::npos) << e.what();
}

TEST(CameraJsonTest, WritesEachDistortionModelInTheFormItReadsBack) {
  const TempDir dir;
  CameraJson camera;
  camera.camera.width = 640;
  camera.camera.height = 480;
  camera.camera.fx = camera.camera.fy = 500;
  camera.camera.cx = 319.5;
  camera.camera.cy = 239.5;
  const std::string path = dir.File("CAMERA.json");

  camera.camera.distortion = {0.1, -0.01, 0.001, 0.002, -0.0003};
  WriteCameraJson(path, camera);
  EXPECT_EQ(nlohmann::json::parse(test::ReadText(path))["distortion"],
            nlohmann::json::parse("[0.1, -0.01, 0.001, 0.002, -0.0003]"));  // the original form
  EXPECT_EQ(ReadCameraJson(path).camera.distortion, camera.camera.distortion);

  camera.camera.distortion = {0.1, -0.01, 0.001, 0.002, -0.0003, 0.5, 0.05, -0.005};
  WriteCameraJson(path, camera);
  EXPECT_EQ(nlohmann::json::parse(test::ReadText(path))["distortion"].size(), 8u);
  EXPECT_EQ(ReadCameraJson(path).camera.distortion, camera.camera.distortion);

  camera.camera.distortion = Distortion{0.1, -0.01, 0, 0, 0.003, -0.0004};
  camera.camera.distortion.model = DistortionModel::kFisheye;
  WriteCameraJson(path, camera);
  const nlohmann::json written = nlohmann::json::parse(test::ReadText(path))["distortion"];
  EXPECT_EQ(written["model"], "fisheye");
  EXPECT_EQ(written["k4"], -0.0004);
  EXPECT_FALSE(written.contains("p1"));
  EXPECT_EQ(ReadCameraJson(path).camera.distortion, camera.camera.distortion);
}

TEST(CameraJsonTest, RoundTrips) {
  const TempDir dir;
  CameraJson camera;
  camera.camera.width = 640;
  camera.camera.height = 480;
  camera.camera.fx = 500.5;
  camera.camera.fy = 501.25;
  camera.camera.cx = 319.5;
  camera.camera.cy = 239.5;
  camera.camera.distortion = {0.1, -0.01, 0.001, 0.002, -0.0003};
  camera.cam_from_world =
      Rigid3d(Eigen::Quaterniond(0.3, -0.4, 0.5, 0.1), Eigen::Vector3d(0.25, -1.5, 7));
  const std::string path = dir.File("out/CAMERA.json");
  WriteCameraJson(path, camera);
  const nlohmann::json written = nlohmann::json::parse(test::ReadText(path));
  EXPECT_EQ(written["cx"], 319.5);
  EXPECT_EQ(written["cam_from_world"]["tvec"][2], 7);

  const CameraJson read = ReadCameraJson(path);
  EXPECT_EQ(read.camera.fx, 500.5);
  EXPECT_EQ(read.camera.cy, 239.5);
  EXPECT_EQ(read.camera.distortion.k3, -0.0003);
  EXPECT_TRUE(read.cam_from_world.ToMatrix4().isApprox(camera.cam_from_world.ToMatrix4(), 1e-15));

  EXPECT_THROW(WriteCameraJson(path, CameraJson()), std::invalid_argument);
}

TEST(CameraJsonTest, ErrorsNameTheField) {
  const TempDir dir;
  FormatError e = ReadError(
      dir, std::string(R"({"width": 4, "height": 3, "fy": 2, "cx": 1, "cy": 1, )") + kPose + "}");
  EXPECT_EQ(e.field(), "(root)");
  EXPECT_NE(std::string(e.what()).find("missing key \"fx\""), std::string::npos) << e.what();

  e = ReadError(dir, R"({"width": 4, "height": 3, "fx": 2, "fy": 2, "cx": 1, "cy": 1,
      "cam_from_world": {"qvec": [1, 0, 0], "tvec": [0, 0, 0]}})");
  EXPECT_EQ(e.field(), "cam_from_world.qvec");
  EXPECT_NE(std::string(e.what()).find("expected 4 numbers"), std::string::npos) << e.what();

  e = ReadError(dir, R"({"width": 4, "height": 3, "fx": 2, "fy": 2, "cx": 1, "cy": 1,
      "cam_from_world": {"qvec": [0, 0, 0, 0], "tvec": [0, 0, 0]}})");
  EXPECT_EQ(e.field(), "cam_from_world.qvec");
  EXPECT_NE(std::string(e.what()).find("zero"), std::string::npos) << e.what();

  e = ReadError(dir,
                std::string(R"({"width": 4, "height": 3, "fx": 0, "fy": 2, "cx": 1, "cy": 1, )") +
                    kPose + "}");
  EXPECT_NE(std::string(e.what()).find("fx is 0"), std::string::npos) << e.what();

  e = ReadError(dir,
                std::string(R"({"width": 0, "height": 3, "fx": 2, "fy": 2, "cx": 1, "cy": 1, )") +
                    kPose + "}");
  EXPECT_EQ(e.field(), "width");

  e = ReadError(dir, std::string(R"({"width": 4, "height": 3, "fx": 2, "fy": 2, "cx": 1, "cy": 1,
      "distortion": [1, 2, 3], )") +
                         kPose + "}");
  EXPECT_EQ(e.field(), "distortion");
}

}  // namespace
}  // namespace ugs
