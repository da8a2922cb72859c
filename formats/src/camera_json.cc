// The project's CAMERA.json: one camera with its pose, in the project's own
// conventions (cam_from_world, OpenCV axes, pixel centres at integers), so
// nothing is converted.
#include <stdexcept>
#include <string>

#include "json_util.h"
#include "ugs/formats/camera_set.h"
#include "ugs/formats/error.h"

namespace ugs {
namespace {

using json_util::Field;
using json_util::ReadDistortion;

int ReadSize(const Field& field) {
  const int size = field.Int();
  if (size <= 0) field.Fail("image size must be positive");
  return size;
}

}  // namespace

CameraJson ReadCameraJson(const std::string& path) {
  const nlohmann::json document = json_util::ReadFile(path);
  const Field root(document, path);
  CameraJson result;
  PinholeCamera& camera = result.camera;
  camera.width = ReadSize(root["width"]);
  camera.height = ReadSize(root["height"]);
  camera.fx = root["fx"].Number();
  camera.fy = root["fy"].Number();
  camera.cx = root["cx"].Number();
  camera.cy = root["cy"].Number();
  if (const auto distortion = root.Optional("distortion")) {
    camera.distortion = ReadDistortion(*distortion);
  }
  if (const std::string problem = camera.Validate(); !problem.empty()) {
    throw FormatError(path, root.Name(), "invalid camera: " + problem);
  }
  const Field pose = root["cam_from_world"];
  const Field qvec = pose["qvec"];
  const Eigen::Vector4d q = qvec.Vector(4);
  try {
    result.cam_from_world = CamFromWorldFromColmap(q, pose["tvec"].Vector(3));
  } catch (const std::invalid_argument& e) {
    qvec.Fail(e.what());
  }
  return result;
}

void WriteCameraJson(const std::string& path, const CameraJson& camera_json) {
  const PinholeCamera& camera = camera_json.camera;
  if (const std::string problem = camera.Validate(); !problem.empty()) {
    throw std::invalid_argument("WriteCameraJson: " + problem);
  }
  Eigen::Vector4d q;
  Eigen::Vector3d t;
  ToColmap(camera_json.cam_from_world, &q, &t);
  // JSON has no NaN: nlohmann would write null and the file would not read back.
  if (!q.allFinite() || !t.allFinite()) {
    throw std::invalid_argument("WriteCameraJson: non-finite pose");
  }
  const Distortion& d = camera.distortion;
  const nlohmann::json document = {
      {"width", camera.width},
      {"height", camera.height},
      {"fx", camera.fx},
      {"fy", camera.fy},
      {"cx", camera.cx},
      {"cy", camera.cy},
      {"distortion", json_util::DistortionJson<nlohmann::json>(d)},
      {"cam_from_world", {{"qvec", {q[0], q[1], q[2], q[3]}}, {"tvec", {t[0], t[1], t[2]}}}},
  };
  json_util::WriteFile(path, document);
}

}  // namespace ugs
