// The INRIA gaussian-splatting trainer's cameras.json (inria_cameras.h).
#include "ugs/formats/inria_cameras.h"

#include <Eigen/Dense>
#include <cmath>
#include <map>
#include <sstream>
#include <string>

#include "json_util.h"
#include "ugs/formats/error.h"

namespace ugs {
namespace {

using json_util::Field;

std::string Text(double x) {
  std::ostringstream text;
  text.precision(10);
  text << x;
  return text.str();
}

// A finite number; NaN / Infinity (read as strings, json_util.h) named as such.
double FiniteNumber(const Field& field) {
  if (json_util::IsNonFiniteToken(field.value())) field.Fail("expected a finite number");
  return field.Number();
}

double PositiveNumber(const Field& field) {
  const double v = FiniteNumber(field);
  if (!(v > 0)) field.Fail("must be positive");
  return v;
}

int PositiveSize(const Field& field) {
  if (json_util::IsNonFiniteToken(field.value())) field.Fail("expected a positive integer");
  const int size = field.Int();
  if (size <= 0) field.Fail("image size must be positive");
  return size;
}

Eigen::Vector3d ReadVector3(const Field& field) {
  if (field.ArraySize() != 3) field.Fail("expected 3 numbers");
  Eigen::Vector3d v;
  for (int i = 0; i < 3; ++i) v[i] = FiniteNumber(field[std::size_t(i)]);
  return v;
}

Eigen::Matrix3d ReadRotation(const Field& field, const std::string& camera) {
  if (field.ArraySize() != 3) field.Fail(camera + ": expected a 3x3 matrix (3 rows of 3 numbers)");
  Eigen::Matrix3d r;
  for (int row = 0; row < 3; ++row) {
    const Field row_field = field[std::size_t(row)];
    if (!row_field.value().is_array() || row_field.value().size() != 3) {
      field.Fail(camera + ": expected a 3x3 matrix (3 rows of 3 numbers)");
    }
    r.row(row) = ReadVector3(row_field).transpose();
  }
  const double orthogonality_error = (r.transpose() * r - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  if (orthogonality_error > kInriaRotationTolerance) {
    field.Fail(camera + ": not a rotation: max |R^T R - I| is " + Text(orthogonality_error) + " (at most " +
               Text(kInriaRotationTolerance) + ")");
  }
  const double determinant = r.determinant();
  if (std::abs(determinant - 1) > kInriaRotationTolerance) {
    field.Fail(camera + ": not a rotation: determinant is " + Text(determinant) + " (must be +1)");
  }
  return r;
}

PosedImage ReadCamera(const Field& entry, std::size_t index) {
  if (!entry.value().is_object()) entry.Fail("expected an object (one camera)");
  PosedImage image;
  entry["id"].Int();  // not used, but the trainer always writes it
  image.name = entry["img_name"].String();
  const std::string camera = "camera " + std::to_string(index) + " (" + image.name + ")";
  PinholeCamera& intrinsics = image.camera;
  intrinsics.width = PositiveSize(entry["width"]);
  intrinsics.height = PositiveSize(entry["height"]);
  intrinsics.fx = PositiveNumber(entry["fx"]);
  intrinsics.fy = PositiveNumber(entry["fy"]);
  intrinsics.cx = 0.5 * intrinsics.width - 0.5;
  intrinsics.cy = 0.5 * intrinsics.height - 0.5;
  if (const std::string problem = intrinsics.Validate(); !problem.empty()) {
    throw FormatError(entry.file(), entry.Name(), camera + ": invalid camera: " + problem);
  }
  const Eigen::Vector3d centre = ReadVector3(entry["position"]);
  const Eigen::Matrix3d world_from_cam = ReadRotation(entry["rotation"], camera);
  // The nearest rotation (polar decomposition) removes the file's rounding.
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(world_from_cam, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Matrix3d rotation = svd.matrixU() * svd.matrixV().transpose();
  image.cam_from_world = Rigid3d(Eigen::Quaterniond(rotation), centre).Inverse();
  return image;
}

}  // namespace

CameraSet ReadInriaCamerasJson(const std::string& path) {
  const nlohmann::json document = json_util::ReadPythonJsonFile(path);
  const Field root(document, path);
  if (!document.is_array()) root.Fail("expected an array of cameras (the INRIA trainer's cameras.json)");
  if (document.empty()) root.Fail("no cameras");
  CameraSet set;
  set.images.reserve(document.size());
  std::map<std::string, std::size_t> index_of_name;
  for (std::size_t i = 0; i < document.size(); ++i) {
    const Field entry = root[i];
    set.images.push_back(ReadCamera(entry, i));
    const auto [it, inserted] = index_of_name.emplace(set.images.back().name, i);
    if (!inserted) {
      entry["img_name"].Fail("duplicate img_name (camera " + std::to_string(it->second) + " has it too)");
    }
  }
  return set;
}

}  // namespace ugs
