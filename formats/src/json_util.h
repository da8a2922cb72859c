// Typed access to parsed JSON for the readers. Every failure is a FormatError
// naming the file, the JSON path ("frames[3].transform_matrix[2][1]") and the
// offending value, so that a user can find the bad entry without a debugger.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <utility>

#include "ugs/formats/camera.h"
#include "ugs/formats/pose.h"

namespace ugs::json_util {

// Caps on every JSON file the project reads (CAMERA.json, Q.json, R.json,
// transforms.json, split files): larger files and deeper nesting are refused
// before or while parsing, so a hostile file cannot exhaust memory or, through
// the recursive dump of an error message, the stack.
inline constexpr std::uintmax_t kMaxJsonBytes = std::uintmax_t{256} << 20;
inline constexpr int kMaxJsonDepth = 64;

// Parses a whole file; FormatError if it cannot be opened, is beyond the caps
// or is not JSON.
nlohmann::json ReadFile(const std::string& path);

// The same for any nlohmann::basic_json (R.json keeps its keys' order).
template <typename Json>
Json ParseFile(const std::string& path);
// ReadFile for files that Python's json module wrote: the bare tokens NaN,
// Infinity and -Infinity it writes for non-finite floats (not JSON) become the
// strings "NaN", "Infinity" and "-Infinity", so a reader can name the field
// holding one (IsNonFiniteToken) instead of failing on the whole file.
nlohmann::json ReadPythonJsonFile(const std::string& path);
// True for the strings ReadPythonJsonFile puts in place of NaN / Infinity.
bool IsNonFiniteToken(const nlohmann::json& value);

// Writes with two-space indentation; FormatError if the file cannot be written.
void WriteFile(const std::string& path, const nlohmann::json& value);

// A JSON value together with where it came from. Holds a reference to the
// value: the parsed document must outlive it.
class Field {
 public:
  // The document root; its path prints as "(root)".
  Field(const nlohmann::json& value, std::string file) : Field(value, std::move(file), "") {}

  const std::string& file() const { return file_; }
  const std::string& path() const { return path_; }
  // The path for messages: "(root)" for the document itself.
  std::string Name() const;

  bool Has(const std::string& key) const;
  // Object member; FormatError if this is not an object or the key is missing.
  Field operator[](const std::string& key) const;
  std::optional<Field> Optional(const std::string& key) const;
  // Array element; FormatError if this is not an array or i is out of range.
  Field operator[](std::size_t i) const;
  std::size_t ArraySize() const;
  // The value itself.
  const nlohmann::json& value() const { return value_; }

  // A finite number.
  double Number() const;
  // An integral number (1080 or 1080.0) within int range.
  int Int() const;
  std::string String() const;
  bool Bool() const;
  // An array of exactly rows arrays of cols numbers each.
  Eigen::MatrixXd Matrix(int rows, int cols) const;
  // An array of exactly n numbers.
  Eigen::VectorXd Vector(int n) const;

  // FormatError(file, path, message + " (value: <compact dump>)").
  [[noreturn]] void Fail(const std::string& message) const;

 private:
  Field(const nlohmann::json& value, std::string file, std::string path)
      : value_(value), file_(std::move(file)), path_(std::move(path)) {}

  const nlohmann::json& value_;
  std::string file_;
  std::string path_;
};

// OpenCV distortion, CAMERA.json's and Q.json's: the radial-tangential
// [k1, k2, p1, p2], [k1, k2, p1, p2, k3] or [k1, k2, p1, p2, k3, k4, k5, k6]
// (OpenCV's distCoeffs order, k4..k6 the rational terms), or an object with
// any of the keys k1 k2 p1 p2 k3 k4 k5 k6 (missing ones are 0) and an
// optional "model": "radial-tangential" (the default) or "fisheye" (then k1..k4
// only; a non-zero p1, p2, k5 or k6 is an error).
Distortion ReadDistortion(const Field& field);

// The form ReadDistortion reads back: [k1, k2, p1, p2, k3] for the original
// 5-coefficient model, all 8 when a rational term is non-zero, and
// {"model": "fisheye", "k1".."k4"} for fisheye.
template <typename Json>
Json DistortionJson(const Distortion& d) {
  if (d.IsFisheye()) {
    return Json{{"model", DistortionModelName(d.model)}, {"k1", d.k1}, {"k2", d.k2}, {"k3", d.k3}, {"k4", d.k4}};
  }
  if (d.IsRational()) return Json::array({d.k1, d.k2, d.p1, d.p2, d.k3, d.k4, d.k5, d.k6});
  return Json::array({d.k1, d.k2, d.p1, d.p2, d.k3});
}

// {"qvec": [w, x, y, z], "tvec": [x, y, z]}, a cam_from_world whose
// quaternion must be unit within kQuaternionNormTolerance (queries.h).
// context (e.g. query "0007") prefixes the message of a bad quaternion.
Rigid3d ReadUnitPose(const Field& field, const std::string& context);

}  // namespace ugs::json_util
