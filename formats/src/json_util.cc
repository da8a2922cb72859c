#include "json_util.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <stdexcept>

#include "ugs/formats/error.h"
#include "ugs/formats/queries.h"

namespace ugs::json_util {
namespace {

// Long values (a whole frames array) would drown the message: keep the start.
std::string Abbreviated(const nlohmann::json& value) {
  constexpr std::size_t kMaxChars = 80;
  std::string text = value.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
  if (text.size() > kMaxChars) text = text.substr(0, kMaxChars) + "...";
  return text;
}

}  // namespace

namespace {

// The parser callback (it sees every value's depth as it is parsed) that
// refuses nesting deeper than kMaxJsonDepth.
template <typename Json>
typename Json::parser_callback_t DepthLimit(const std::string& path) {
  return [path](int depth, nlohmann::json::parse_event_t, Json&) {
    if (depth > kMaxJsonDepth) {
      throw FormatError(path, "json", "nested deeper than " + std::to_string(kMaxJsonDepth) + " levels");
    }
    return true;
  };
}

// The file opened for reading, refused beyond kMaxJsonBytes.
std::ifstream OpenJsonFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw FormatError(path, "file", "cannot be opened for reading");
  std::error_code error;
  const std::uintmax_t size = std::filesystem::file_size(path, error);
  if (!error && size > kMaxJsonBytes) {
    throw FormatError(path, "file",
                      std::to_string(size) + " bytes (JSON files are read up to " + std::to_string(kMaxJsonBytes) +
                          " bytes)");
  }
  return in;
}

}  // namespace

template <typename Json>
Json ParseFile(const std::string& path) {
  std::ifstream in = OpenJsonFile(path);
  try {
    return Json::parse(in, DepthLimit<Json>(path));
  } catch (const nlohmann::json::exception& e) {  // syntax, or a number beyond double range
    throw FormatError(path, "json", std::string("not valid JSON: ") + e.what());
  }
}

template nlohmann::json ParseFile<nlohmann::json>(const std::string& path);
template nlohmann::ordered_json ParseFile<nlohmann::ordered_json>(const std::string& path);

nlohmann::json ReadFile(const std::string& path) { return ParseFile<nlohmann::json>(path); }

namespace {
constexpr const char* kNonFiniteTokens[] = {"-Infinity", "Infinity", "NaN"};
}  // namespace

bool IsNonFiniteToken(const nlohmann::json& value) {
  if (!value.is_string()) return false;
  const std::string& text = value.get_ref<const std::string&>();
  for (const char* token : kNonFiniteTokens) {
    if (text == token) return true;
  }
  return false;
}

nlohmann::json ReadPythonJsonFile(const std::string& path) {
  std::ifstream in = OpenJsonFile(path);
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  // Outside strings, quote the tokens; inside, copy (escapes included).
  std::string quoted;
  quoted.reserve(text.size());
  bool in_string = false;
  for (std::size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (in_string) {
      quoted += c;
      if (c == '\\' && i + 1 < text.size()) {
        quoted += text[++i];
      } else if (c == '"') {
        in_string = false;
      }
      continue;
    }
    if (c == '"') in_string = true;
    bool replaced = false;
    for (const std::string token : kNonFiniteTokens) {
      if (text.compare(i, token.size(), token) == 0) {
        quoted += '"' + token + '"';
        i += token.size() - 1;
        replaced = true;
        break;
      }
    }
    if (!replaced) quoted += c;
  }
  try {
    return nlohmann::json::parse(quoted, DepthLimit<nlohmann::json>(path));
  } catch (const nlohmann::json::exception& e) {
    throw FormatError(path, "json", std::string("not valid JSON: ") + e.what());
  }
}

void WriteFile(const std::string& path, const nlohmann::json& value) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) throw FormatError(path, "file", "cannot be opened for writing");
  out << value.dump(2) << '\n';
  out.close();
  if (!out) throw FormatError(path, "file", "write failed");
}

std::string Field::Name() const { return path_.empty() ? "(root)" : path_; }

void Field::Fail(const std::string& message) const {
  throw FormatError(file_, Name(), message + " (value: " + Abbreviated(value_) + ")");
}

bool Field::Has(const std::string& key) const { return value_.is_object() && value_.contains(key); }

Field Field::operator[](const std::string& key) const {
  if (!value_.is_object()) Fail("expected an object with key \"" + key + "\"");
  const auto it = value_.find(key);
  if (it == value_.end()) {
    throw FormatError(file_, Name(), "missing key \"" + key + "\"");
  }
  return Field(*it, file_, path_.empty() ? key : path_ + "." + key);
}

std::optional<Field> Field::Optional(const std::string& key) const {
  if (!Has(key)) return std::nullopt;
  return (*this)[key];
}

Field Field::operator[](std::size_t i) const {
  const std::size_t size = ArraySize();
  if (i >= size) {
    Fail("index " + std::to_string(i) + " out of range for " + std::to_string(size) + " elements");
  }
  return Field(value_[i], file_, path_ + "[" + std::to_string(i) + "]");
}

std::size_t Field::ArraySize() const {
  if (!value_.is_array()) Fail("expected an array");
  return value_.size();
}

double Field::Number() const {
  if (!value_.is_number()) Fail("expected a number");
  const double x = value_.get<double>();
  // Parsed files cannot hold NaN or infinity (nlohmann rejects 1e999), but
  // documents built in code can.
  if (!std::isfinite(x)) Fail("expected a finite number");
  return x;
}

int Field::Int() const {
  const double x = Number();
  if (x != std::floor(x) || x < std::numeric_limits<int>::min() ||
      x > std::numeric_limits<int>::max()) {
    Fail("expected an integer");
  }
  return static_cast<int>(x);
}

std::string Field::String() const {
  if (!value_.is_string()) Fail("expected a string");
  return value_.get<std::string>();
}

bool Field::Bool() const {
  if (!value_.is_boolean()) Fail("expected true or false");
  return value_.get<bool>();
}

Eigen::MatrixXd Field::Matrix(int rows, int cols) const {
  if (ArraySize() != std::size_t(rows)) {
    Fail("expected " + std::to_string(rows) + " rows of " + std::to_string(cols) + " numbers");
  }
  Eigen::MatrixXd m(rows, cols);
  for (int r = 0; r < rows; ++r) m.row(r) = (*this)[r].Vector(cols).transpose();
  return m;
}

Eigen::VectorXd Field::Vector(int n) const {
  if (ArraySize() != std::size_t(n)) Fail("expected " + std::to_string(n) + " numbers");
  Eigen::VectorXd v(n);
  for (int i = 0; i < n; ++i) v[i] = (*this)[i].Number();
  return v;
}

Distortion ReadDistortion(const Field& field) {
  Distortion d;
  struct Coefficient {
    const char* name;
    double* value;
    bool fisheye;  // one of the fisheye model's k1..k4
  };
  const Coefficient coefficients[] = {{"k1", &d.k1, true},  {"k2", &d.k2, true},  {"p1", &d.p1, false},
                                      {"p2", &d.p2, false}, {"k3", &d.k3, true},  {"k4", &d.k4, true},
                                      {"k5", &d.k5, false}, {"k6", &d.k6, false}};
  bool is_object_form = field.Has("model");
  for (const Coefficient& c : coefficients) is_object_form = is_object_form || field.Has(c.name);
  if (is_object_form) {
    if (const auto model = field.Optional("model")) {
      const std::string name = model->String();
      if (name == DistortionModelName(DistortionModel::kFisheye)) {
        d.model = DistortionModel::kFisheye;
      } else if (name != DistortionModelName(DistortionModel::kRadialTangential)) {
        model->Fail("unknown distortion model (known: \"radial-tangential\", \"fisheye\")");
      }
    }
    for (const Coefficient& c : coefficients) {
      const auto value = field.Optional(c.name);
      if (!value) continue;
      *c.value = value->Number();
      if (d.IsFisheye() && !c.fisheye && *c.value != 0) {
        value->Fail("the fisheye model has k1, k2, k3, k4 only (must be absent or 0)");
      }
    }
    return d;
  }
  // OpenCV's distCoeffs order.
  double* const values[] = {&d.k1, &d.k2, &d.p1, &d.p2, &d.k3, &d.k4, &d.k5, &d.k6};
  const std::size_t size = field.ArraySize();
  if (size != 4 && size != 5 && size != 8) {
    field.Fail(
        "expected [k1, k2, p1, p2], [k1, k2, p1, p2, k3], [k1, k2, p1, p2, k3, k4, k5, k6] or an object "
        "with those keys (and \"model\")");
  }
  for (std::size_t i = 0; i < size; ++i) *values[i] = field[i].Number();
  return d;
}

Rigid3d ReadUnitPose(const Field& field, const std::string& context) {
  const Field qvec = field["qvec"];
  const Eigen::Vector4d q = qvec.Vector(4);
  const Eigen::Vector3d t = field["tvec"].Vector(3);
  try {
    return CamFromWorldFromUnitQuaternion(q, t);
  } catch (const std::invalid_argument& e) {
    qvec.Fail(context + ": " + e.what());
  }
}

}  // namespace ugs::json_util
