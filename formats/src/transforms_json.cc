// NeRF / instant-ngp / nerfstudio transforms.json.
//
// Intrinsics may sit at the top level (instant-ngp, one camera for all frames)
// or in each frame (nerfstudio, several cameras); a frame's own keys win. cx,
// cy follow COLMAP's convention (pixel centres at i + 0.5, colmap2nerf copies
// them), so 0.5 is subtracted on reading and added on writing.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <numbers>
#include <optional>
#include <stdexcept>
#include <string>

#include "json_util.h"
#include "ugs/formats/camera_set.h"
#include "ugs/formats/error.h"

namespace ugs {
namespace {

namespace fs = std::filesystem;
using json_util::Field;

// The distortion models whose parameters fit Distortion; anything else
// (equirectangular, other fisheye models) would be silently wrong if read as
// pinhole. OPENCV_FISHEYE is nerfstudio's (k1..k4, cv::fisheye); FULL_OPENCV
// adds the rational k4..k6 (read whatever the model, when present).
bool IsSupportedCameraModel(const std::string& model) {
  return model == "OPENCV" || model == "PINHOLE" || model == "SIMPLE_PINHOLE" ||
         model == "SIMPLE_RADIAL" || model == "RADIAL" || model == "OPENCV_FISHEYE" ||
         model == "FULL_OPENCV";
}

// Looks intrinsics up in a frame, then at the top level.
class IntrinsicsScope {
 public:
  IntrinsicsScope(const Field& frame, const Field& root) : frame_(frame), root_(root) {}

  std::optional<Field> Find(const std::string& key) const {
    if (auto field = frame_.Optional(key)) return field;
    return root_.Optional(key);
  }
  double NumberOr(const std::string& key, double fallback) const {
    const auto field = Find(key);
    return field ? field->Number() : fallback;
  }
  int Size(const std::string& key) const {
    const auto field = Find(key);
    if (!field) {
      throw FormatError(frame_.file(), frame_.Name(),
                        "missing key \"" + key + "\" (in the frame or at the top level)");
    }
    const int size = field->Int();
    if (size <= 0) field->Fail("image size must be positive");
    return size;
  }
  // Focal length along one axis from fl_<axis> or camera_angle_<axis>,
  // whichever the innermost scope that has either gives; fl_ wins within a
  // scope. Empty when neither scope has either.
  std::optional<double> Focal(const std::string& axis, int size) const {
    for (const Field* scope : {&frame_, &root_}) {
      if (auto fl = scope->Optional("fl_" + axis)) return Positive(*fl);
      if (auto angle = scope->Optional("camera_angle_" + axis)) {
        const double a = angle->Number();
        if (!(a > 0 && a < std::numbers::pi)) {
          angle->Fail("field of view must be in (0, pi) radians");
        }
        return 0.5 * size / std::tan(0.5 * a);
      }
    }
    return std::nullopt;
  }

 private:
  static double Positive(const Field& field) {
    const double v = field.Number();
    if (!(v > 0)) field.Fail("focal length must be positive");
    return v;
  }

  const Field& frame_;
  const Field& root_;
};

PinholeCamera ReadIntrinsics(const IntrinsicsScope& scope, const Field& frame) {
  bool opencv_fisheye = false;
  if (const auto model = scope.Find("camera_model")) {
    if (!IsSupportedCameraModel(model->String())) {
      model->Fail(
          "unsupported camera model (supported: OPENCV, PINHOLE, SIMPLE_PINHOLE, "
          "SIMPLE_RADIAL, RADIAL, OPENCV_FISHEYE, FULL_OPENCV)");
    }
    opencv_fisheye = model->String() == "OPENCV_FISHEYE";
  }
  if (const auto fisheye = scope.Find("is_fisheye"); fisheye && fisheye->Bool()) {
    fisheye->Fail("fisheye cameras are not supported");
  }
  PinholeCamera camera;
  camera.width = scope.Size("w");
  camera.height = scope.Size("h");
  const std::optional<double> fx = scope.Focal("x", camera.width);
  const std::optional<double> fy = scope.Focal("y", camera.height);
  if (!fx && !fy) {
    throw FormatError(frame.file(), frame.Name(),
                      "no focal length: none of fl_x, fl_y, camera_angle_x, camera_angle_y");
  }
  // Square pixels when only one axis is given, as instant-ngp does.
  camera.fx = fx ? *fx : *fy;
  camera.fy = fy ? *fy : *fx;
  camera.cx = scope.NumberOr("cx", 0.5 * camera.width) - 0.5;
  camera.cy = scope.NumberOr("cy", 0.5 * camera.height) - 0.5;
  Distortion& d = camera.distortion;
  d.k1 = scope.NumberOr("k1", 0);
  d.k2 = scope.NumberOr("k2", 0);
  d.k3 = scope.NumberOr("k3", 0);
  d.k4 = scope.NumberOr("k4", 0);
  if (opencv_fisheye) {
    // k1..k4 only: a fisheye camera's tangential or rational terms would be
    // dropped silently.
    d.model = DistortionModel::kFisheye;
    for (const char* key : {"p1", "p2", "k5", "k6"}) {
      if (const auto field = scope.Find(key); field && field->Number() != 0) {
        field->Fail("OPENCV_FISHEYE takes k1, k2, k3, k4 only (must be absent or 0)");
      }
    }
  } else {
    d.p1 = scope.NumberOr("p1", 0);
    d.p2 = scope.NumberOr("p2", 0);
    d.k5 = scope.NumberOr("k5", 0);
    d.k6 = scope.NumberOr("k6", 0);
  }
  if (const std::string problem = camera.Validate(); !problem.empty()) {
    throw FormatError(frame.file(), frame.Name(), "invalid camera: " + problem);
  }
  return camera;
}

// Blender-made NeRF sets write "./train/r_0" for "./train/r_0.png".
std::string ResolveImagePath(const fs::path& folder, const std::string& file_path) {
  const fs::path path = (folder / file_path).lexically_normal();
  if (path.has_extension() || fs::exists(path)) return path.string();
  for (const char* extension : {".png", ".jpg", ".jpeg"}) {
    fs::path candidate = path;
    candidate += extension;
    if (fs::exists(candidate)) return candidate.string();
  }
  return fs::path(path).concat(".png").string();
}

PosedImage ReadFrame(const Field& frame, const Field& root, const fs::path& folder) {
  const IntrinsicsScope scope(frame, root);
  PosedImage image;
  image.camera = ReadIntrinsics(scope, frame);
  image.name = frame["file_path"].String();
  image.image_path = ResolveImagePath(folder, image.name);
  const Field matrix = frame["transform_matrix"];
  try {
    image.cam_from_world = CamFromWorldFromNerfTransform(matrix.Matrix(4, 4));
  } catch (const std::invalid_argument& e) {
    matrix.Fail(e.what());
  }
  return image;
}

bool SameIntrinsics(const PinholeCamera& a, const PinholeCamera& b) {
  return a.width == b.width && a.height == b.height && a.fx == b.fx && a.fy == b.fy &&
         a.cx == b.cx && a.cy == b.cy && a.distortion == b.distortion;
}

void PutIntrinsics(const PinholeCamera& camera, nlohmann::json* out) {
  nlohmann::json& j = *out;
  // camera_angle_* for readers that know only the original NeRF keys.
  j["camera_angle_x"] = 2 * std::atan(0.5 * camera.width / camera.fx);
  j["camera_angle_y"] = 2 * std::atan(0.5 * camera.height / camera.fy);
  j["fl_x"] = camera.fx;
  j["fl_y"] = camera.fy;
  j["cx"] = camera.cx + 0.5;
  j["cy"] = camera.cy + 0.5;
  j["w"] = camera.width;
  j["h"] = camera.height;
  const Distortion& d = camera.distortion;
  if (d.IsFisheye()) {
    // nerfstudio's fisheye: without camera_model a reader would take k1.. as
    // radial-tangential.
    j["camera_model"] = "OPENCV_FISHEYE";
    j["k1"] = d.k1;
    j["k2"] = d.k2;
    j["k3"] = d.k3;
    j["k4"] = d.k4;
    return;
  }
  j["k1"] = d.k1;
  j["k2"] = d.k2;
  j["p1"] = d.p1;
  j["p2"] = d.p2;
  j["k3"] = d.k3;
  if (d.IsRational()) {
    // A reader that knows only k1..k3 would drop the rational terms: name the
    // model so that it refuses the file instead.
    j["camera_model"] = "FULL_OPENCV";
    j["k4"] = d.k4;
    j["k5"] = d.k5;
    j["k6"] = d.k6;
  }
}

nlohmann::json MatrixJson(const Eigen::Matrix4d& m) {
  nlohmann::json rows = nlohmann::json::array();
  for (int r = 0; r < 4; ++r) rows.push_back({m(r, 0), m(r, 1), m(r, 2), m(r, 3)});
  return rows;
}

}  // namespace

CameraSet ReadTransformsJson(const std::string& path) {
  const nlohmann::json document = json_util::ReadFile(path);
  const Field root(document, path);
  const Field frames = root["frames"];
  const fs::path folder = fs::path(path).parent_path();
  CameraSet set;
  set.images.reserve(frames.ArraySize());
  for (std::size_t i = 0; i < frames.ArraySize(); ++i) {
    set.images.push_back(ReadFrame(frames[i], root, folder));
  }
  return set;
}

// file_path is each image's name as read (relative to the source's folder), so
// the file belongs next to the images it describes.
void WriteTransformsJson(const std::string& path, const CameraSet& set) {
  for (std::size_t i = 0; i < set.images.size(); ++i) {
    if (const std::string problem = set.images[i].camera.Validate(); !problem.empty()) {
      throw std::invalid_argument("WriteTransformsJson: image " + std::to_string(i) + " (" +
                                  set.images[i].name + "): " + problem);
    }
  }
  const bool shared =
      !set.images.empty() &&
      std::all_of(set.images.begin(), set.images.end(), [&](const PosedImage& image) {
        return SameIntrinsics(image.camera, set.images.front().camera);
      });
  nlohmann::json document = nlohmann::json::object();
  if (shared) PutIntrinsics(set.images.front().camera, &document);
  nlohmann::json frames = nlohmann::json::array();
  for (const PosedImage& image : set.images) {
    nlohmann::json frame;
    frame["file_path"] = image.name.empty() ? image.image_path : image.name;
    if (!shared) PutIntrinsics(image.camera, &frame);
    const Eigen::Matrix4d transform = NerfTransform(image.cam_from_world);
    // JSON has no NaN: nlohmann would write null and the file would not read back.
    if (!transform.allFinite()) {
      throw std::invalid_argument("WriteTransformsJson: non-finite pose for " + image.name);
    }
    frame["transform_matrix"] = MatrixJson(transform);
    frames.push_back(std::move(frame));
  }
  document["frames"] = std::move(frames);
  json_util::WriteFile(path, document);
}

}  // namespace ugs
