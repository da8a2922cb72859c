#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <filesystem>
#include <string>

#include "test_util.h"
#include "ugs/formats/camera_set.h"
#include "ugs/formats/error.h"
#include "ugs/formats/inria_cameras.h"

namespace ugs {
namespace {

namespace fs = std::filesystem;
using test::TempDir;
using test::WriteText;

// Camera 0 sits at (1, 2, 3) looking along world +x, image down along world -z
// and image right along world -y: the rotation's columns are those axes.
constexpr const char* kCameraAtOneTwoThree = R"({"id": 0, "img_name": "DSC_0001",
    "width": 640, "height": 480,
    "position": [1, 2, 3],
    "rotation": [[0, 0, 1], [-1, 0, 0], [0, -1, 0]],
    "fy": 400.0, "fx": 500.0})";
constexpr const char* kIdentityCamera = R"({"id": 1, "img_name": "DSC_0002",
    "width": 1920, "height": 1081, "position": [0, 0, 0],
    "rotation": [[1, 0, 0], [0, 1, 0], [0, 0, 1]], "fy": 1000, "fx": 1000})";

std::string TwoCameras() { return std::string("[") + kCameraAtOneTwoThree + ",\n" + kIdentityCamera + "]"; }

// The second camera with one field's text (e.g. "\"fx\": -3") put in place of
// key's entry.
std::string SecondCameraWith(const std::string& key, const std::string& replacement) {
  std::string second = kIdentityCamera;
  const std::size_t start = second.find("\"" + key + "\"");
  EXPECT_NE(start, std::string::npos) << key;
  // The entry runs to the next top-level comma or the closing brace.
  std::size_t end = start;
  int depth = 0;
  for (; end < second.size(); ++end) {
    const char c = second[end];
    if (c == '[') ++depth;
    if (c == ']') --depth;
    if (depth == 0 && (c == ',' || c == '}')) break;
  }
  second.replace(start, end - start, replacement);
  return std::string("[") + kCameraAtOneTwoThree + ",\n" + second + "]";
}

// The FormatError thrown by ReadInriaCamerasJson on a cameras.json holding text.
FormatError ReadError(const TempDir& dir, const std::string& text) {
  const std::string path = dir.File("cameras.json");
  WriteText(path, text);
  try {
    ReadInriaCamerasJson(path);
  } catch (const FormatError& e) {
    return e;
  }
  ADD_FAILURE() << "no error for " << text;
  return FormatError("", "", "");
}

// The error names the file, the field and (in its message) the value.
void ExpectError(const TempDir& dir, const std::string& text, const std::string& field,
                 const std::string& in_message) {
  const FormatError e = ReadError(dir, text);
  EXPECT_EQ(e.file(), dir.File("cameras.json")) << text;
  EXPECT_EQ(e.field(), field) << e.what();
  EXPECT_NE(std::string(e.what()).find(dir.File("cameras.json")), std::string::npos) << e.what();
  EXPECT_NE(std::string(e.what()).find(field), std::string::npos) << e.what();
  EXPECT_NE(std::string(e.what()).find(in_message), std::string::npos) << e.what();
}

TEST(InriaCamerasJsonTest, ReadsAHandComputedCamera) {
  const TempDir dir;
  const std::string path = dir.File("cameras.json");
  WriteText(path, TwoCameras());
  const CameraSet set = ReadInriaCamerasJson(path);
  ASSERT_EQ(set.images.size(), 2u);
  EXPECT_TRUE(set.points3D_in_world.empty());

  const PosedImage& image = set.images[0];
  EXPECT_EQ(image.name, "DSC_0001");
  EXPECT_EQ(image.image_path, "");  // the file names no image files
  EXPECT_EQ(image.camera.width, 640);
  EXPECT_EQ(image.camera.height, 480);
  EXPECT_EQ(image.camera.fx, 500);
  EXPECT_EQ(image.camera.fy, 400);
  EXPECT_EQ(image.camera.cx, 319.5);  // the image centre, pixel centres at integers
  EXPECT_EQ(image.camera.cy, 239.5);
  EXPECT_TRUE(image.camera.distortion.IsZero());

  const Eigen::Vector3d centre(1, 2, 3);
  EXPECT_LT((image.cam_from_world * centre).norm(), 1e-15);
  EXPECT_LT((CameraCentreInWorld(image.cam_from_world) - centre).norm(), 1e-15);
  // (10, -1, -2) from the centre: 10 ahead, 1 right (world -y), 2 down (world -z).
  const Eigen::Vector3d in_cam = image.cam_from_world * Eigen::Vector3d(11, 1, 1);
  EXPECT_LT((in_cam - Eigen::Vector3d(1, 2, 10)).norm(), 1e-14);
  const Eigen::Vector2d pixel = image.camera.Project(in_cam);
  EXPECT_NEAR(pixel.x(), 500 * 0.1 + 319.5, 1e-12);
  EXPECT_NEAR(pixel.y(), 400 * 0.2 + 239.5, 1e-12);

  const PosedImage& second = set.images[1];
  EXPECT_EQ(second.name, "DSC_0002");
  EXPECT_EQ(second.camera.cx, 959.5);
  EXPECT_EQ(second.camera.cy, 540.0);  // odd height: the centre of the middle row
  EXPECT_LT((second.cam_from_world.ToMatrix4() - Eigen::Matrix4d::Identity()).norm(), 1e-15);
}

TEST(InriaCamerasJsonTest, RemovesRoundingFromTheRotation) {
  const TempDir dir;
  const std::string path = dir.File("cameras.json");
  // The trainer's floats: a rotation about z by 30 degrees to 7 digits.
  WriteText(path, R"([{"id": 0, "img_name": "a", "width": 10, "height": 10, "position": [0, 0, 0],
      "rotation": [[0.8660254, -0.5, 0], [0.5, 0.8660254, 0], [0, 0, 1]], "fx": 5, "fy": 5}])");
  const CameraSet set = ReadInriaCamerasJson(path);
  const Eigen::Matrix3d r = set.images[0].cam_from_world.rotation.toRotationMatrix();
  EXPECT_LT((r.transpose() * r - Eigen::Matrix3d::Identity()).norm(), 1e-15);
  EXPECT_NEAR(r(1, 0), -0.5, 1e-7);  // cam_from_world is the transpose
}

TEST(InriaCamerasJsonTest, NonFiniteTokensInsideStringsAreText) {
  const TempDir dir;
  const std::string path = dir.File("cameras.json");
  WriteText(path, R"([{"id": 0, "img_name": "NaN \"Infinity\" -Infinity", "width": 10, "height": 10,
      "position": [0, 0, 0], "rotation": [[1, 0, 0], [0, 1, 0], [0, 0, 1]], "fx": 5, "fy": 5}])");
  EXPECT_EQ(ReadInriaCamerasJson(path).images[0].name, "NaN \"Infinity\" -Infinity");
}

TEST(InriaCamerasJsonTest, ReadCameraSetReadsTheFileAndItsFolder) {
  const TempDir dir;
  WriteText(dir.File("output/cameras.json"), TwoCameras());
  EXPECT_EQ(ReadCameraSet(dir.File("output/cameras.json")).images.size(), 2u);
  EXPECT_EQ(ReadCameraSet((dir.path() / "output").string()).images.size(), 2u);
  EXPECT_EQ(ReadCameraSet((dir.path() / "output").string()).images[1].name, "DSC_0002");

  // A transforms.json in the same folder comes first.
  WriteText(dir.File("output/transforms.json"),
            R"({"fl_x": 5, "w": 10, "h": 10, "frames": [{"file_path": "x.png",
                "transform_matrix": [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]}]})");
  EXPECT_EQ(ReadCameraSet((dir.path() / "output").string()).images.size(), 1u);
  EXPECT_EQ(ReadCameraSet(dir.File("output/cameras.json")).images.size(), 2u);

  // A malformed cameras.json is reported as one, not as a transforms.json.
  WriteText(dir.File("bad/cameras.json"), "{}");
  try {
    ReadCameraSet((dir.path() / "bad").string());
    ADD_FAILURE() << "no error";
  } catch (const FormatError& e) {
    EXPECT_EQ(e.file(), (dir.path() / "bad" / "cameras.json").string());
    EXPECT_NE(std::string(e.what()).find("expected an array of cameras"), std::string::npos) << e.what();
  }
}

TEST(InriaCamerasJsonTest, RefusesAFileThatIsNotAnArray) {
  const TempDir dir;
  ExpectError(dir, R"({"cameras": []})", "(root)", "expected an array of cameras");
  ExpectError(dir, "[]", "(root)", "no cameras");
  ExpectError(dir, "[3]", "[0]", "expected an object (one camera) (value: 3)");
}

TEST(InriaCamerasJsonTest, RefusesTruncatedJson) {
  const TempDir dir;
  const std::string text = TwoCameras();
  ExpectError(dir, text.substr(0, text.size() / 2), "json", "not valid JSON");
}

TEST(InriaCamerasJsonTest, RefusesMissingFields) {
  const TempDir dir;
  for (const char* key : {"id", "img_name", "width", "height", "position", "rotation", "fx", "fy"}) {
    SCOPED_TRACE(key);
    std::string text = SecondCameraWith(key, "\"unused\": 0");
    ExpectError(dir, text, "[1]", std::string("missing key \"") + key + "\"");
  }
}

TEST(InriaCamerasJsonTest, RefusesWrongTypes) {
  const TempDir dir;
  ExpectError(dir, SecondCameraWith("img_name", R"("img_name": 7)"), "[1].img_name",
              "expected a string (value: 7)");
  ExpectError(dir, SecondCameraWith("id", R"("id": "one")"), "[1].id", "expected a number (value: \"one\")");
  ExpectError(dir, SecondCameraWith("width", R"("width": 1920.5)"), "[1].width",
              "expected an integer (value: 1920.5)");
  ExpectError(dir, SecondCameraWith("height", R"("height": "1080")"), "[1].height",
              "expected a number (value: \"1080\")");
  ExpectError(dir, SecondCameraWith("fx", R"("fx": [1000])"), "[1].fx", "expected a number (value: [1000])");
  ExpectError(dir, SecondCameraWith("position", R"("position": [0, 0])"), "[1].position",
              "expected 3 numbers (value: [0,0])");
  ExpectError(dir, SecondCameraWith("position", R"("position": [0, null, 0])"), "[1].position[1]",
              "expected a number (value: null)");
  ExpectError(dir, SecondCameraWith("rotation", R"("rotation": [[1, 0, 0], [0, true, 0], [0, 0, 1]])"),
              "[1].rotation[1][1]", "expected a number (value: true)");
}

TEST(InriaCamerasJsonTest, RefusesNonFiniteAndNonPositiveValues) {
  const TempDir dir;
  // Python's json writes NaN and Infinity, which are not JSON.
  ExpectError(dir, SecondCameraWith("fx", R"("fx": NaN)"), "[1].fx", "finite number (value: \"NaN\")");
  ExpectError(dir, SecondCameraWith("fy", R"("fy": Infinity)"), "[1].fy",
              "finite number (value: \"Infinity\")");
  ExpectError(dir, SecondCameraWith("position", R"("position": [0, -Infinity, 0])"), "[1].position[1]",
              "finite number (value: \"-Infinity\")");
  ExpectError(dir, SecondCameraWith("fx", R"("fx": -1000)"), "[1].fx", "must be positive (value: -1000)");
  ExpectError(dir, SecondCameraWith("fy", R"("fy": 0)"), "[1].fy", "must be positive (value: 0)");
  ExpectError(dir, SecondCameraWith("width", R"("width": 0)"), "[1].width", "must be positive (value: 0)");
  ExpectError(dir, SecondCameraWith("height", R"("height": -5)"), "[1].height", "must be positive (value: -5)");
  ExpectError(dir, SecondCameraWith("width", R"("width": 100000)"), "[1]",
              "camera 1 (DSC_0002): invalid camera: width is 100000");
}

TEST(InriaCamerasJsonTest, RefusesARotationThatIsNotOne) {
  const TempDir dir;
  ExpectError(dir, SecondCameraWith("rotation", R"("rotation": [[1, 0, 0], [0, 1, 0]])"), "[1].rotation",
              "camera 1 (DSC_0002): expected a 3x3 matrix");
  ExpectError(dir, SecondCameraWith("rotation", R"("rotation": [[1, 0, 0], [0, 1], [0, 0, 1]])"),
              "[1].rotation", "camera 1 (DSC_0002): expected a 3x3 matrix");
  ExpectError(dir, SecondCameraWith("rotation", R"("rotation": [1, 0, 0, 0, 1, 0, 0, 0, 1])"), "[1].rotation",
              "expected a 3x3 matrix");
  ExpectError(dir, SecondCameraWith("rotation", R"("rotation": [[1, 0, 0], [0, 1.01, 0], [0, 0, 1]])"),
              "[1].rotation", "camera 1 (DSC_0002): not a rotation: max |R^T R - I| is 0.0201");
  ExpectError(dir, SecondCameraWith("rotation", R"("rotation": [[1, 0, 0], [0, 1, 0], [0, 0, -1]])"),
              "[1].rotation", "camera 1 (DSC_0002): not a rotation: determinant is -1");
  // Within the tolerance: the trainer's float32 rounding.
  const std::string path = dir.File("cameras.json");
  WriteText(path, SecondCameraWith("rotation", R"("rotation": [[1, 0, 0], [0, 1.00001, 0], [0, 0, 1]])"));
  EXPECT_EQ(ReadInriaCamerasJson(path).images.size(), 2u);
}

TEST(InriaCamerasJsonTest, RefusesDuplicateImageNames) {
  const TempDir dir;
  ExpectError(dir, SecondCameraWith("img_name", R"("img_name": "DSC_0001")"), "[1].img_name",
              "duplicate img_name (camera 0 has it too) (value: \"DSC_0001\")");
}

}  // namespace
}  // namespace ugs
