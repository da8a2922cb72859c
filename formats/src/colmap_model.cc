// COLMAP sparse models (cameras, images, points3D; .bin or .txt) in the
// layouts of COLMAP's docs (colmap.github.io/format.html). Binary readers
// check every count against the bytes left in the file before allocating, so
// a corrupt count fails with a message instead of a bad_alloc.
#include <algorithm>
#include <bit>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "ugs/formats/camera_set.h"
#include "ugs/formats/error.h"

namespace ugs {
namespace {

namespace fs = std::filesystem;

// COLMAP writes little-endian; the reader copies bytes as they are.
static_assert(std::endian::native == std::endian::little, "big-endian hosts are not supported");

struct CameraModel {
  int id;
  const char* name;
  int num_params;
  bool supported;
};

// COLMAP's model ids. FULL_OPENCV (k3 and the rational k4..k6) is written
// for cameras with any of those, OPENCV_FISHEYE for fisheye cameras.
constexpr CameraModel kCameraModels[] = {
    {0, "SIMPLE_PINHOLE", 3, true},
    {1, "PINHOLE", 4, true},
    {2, "SIMPLE_RADIAL", 4, true},
    {3, "RADIAL", 5, true},
    {4, "OPENCV", 8, true},
    {5, "OPENCV_FISHEYE", 8, true},
    {6, "FULL_OPENCV", 12, true},
    {7, "FOV", 5, false},
    {8, "SIMPLE_RADIAL_FISHEYE", 4, false},
    {9, "RADIAL_FISHEYE", 5, false},
    {10, "THIN_PRISM_FISHEYE", 12, false},
    {11, "RAD_TAN_THIN_PRISM_FISHEYE", 16, false},
};
constexpr const char* kSupportedModels =
    "SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL, OPENCV, OPENCV_FISHEYE, FULL_OPENCV";

const CameraModel* ModelById(int64_t id) {
  for (const CameraModel& model : kCameraModels) {
    if (model.id == id) return &model;
  }
  return nullptr;
}
const CameraModel* ModelByName(const std::string& name) {
  for (const CameraModel& model : kCameraModels) {
    if (name == model.name) return &model;
  }
  return nullptr;
}

void CheckSupported(const CameraModel& model, const std::string& file, const std::string& record) {
  if (!model.supported) {
    throw FormatError(file, record,
                      std::string("camera model ") + model.name +
                          " is not supported (supported: " + kSupportedModels + ")");
  }
}

// COLMAP's parameter order per model -> our camera, cx, cy moved from
// COLMAP's i + 0.5 pixel centres to ours.
PinholeCamera ToPinhole(const CameraModel& model, uint64_t width, uint64_t height,
                        const std::vector<double>& p, const std::string& file,
                        const std::string& record) {
  constexpr uint64_t kMaxSize = std::numeric_limits<int>::max();
  if (width == 0 || height == 0 || width > kMaxSize || height > kMaxSize) {
    throw FormatError(file, record,
                      "invalid image size " + std::to_string(width) + "x" + std::to_string(height));
  }
  PinholeCamera camera;
  camera.width = int(width);
  camera.height = int(height);
  Distortion& d = camera.distortion;
  const std::string name = model.name;
  if (name == "SIMPLE_PINHOLE" || name == "SIMPLE_RADIAL" || name == "RADIAL") {
    camera.fx = camera.fy = p[0];
    camera.cx = p[1];
    camera.cy = p[2];
    if (name != "SIMPLE_PINHOLE") d.k1 = p[3];
    if (name == "RADIAL") d.k2 = p[4];
  } else if (name == "OPENCV_FISHEYE") {  // fx fy cx cy k1 k2 k3 k4
    camera.fx = p[0];
    camera.fy = p[1];
    camera.cx = p[2];
    camera.cy = p[3];
    d.model = DistortionModel::kFisheye;
    d.k1 = p[4];
    d.k2 = p[5];
    d.k3 = p[6];
    d.k4 = p[7];
  } else {  // PINHOLE, OPENCV, FULL_OPENCV: fx fy cx cy k1 k2 p1 p2 k3 k4 k5 k6
    camera.fx = p[0];
    camera.fy = p[1];
    camera.cx = p[2];
    camera.cy = p[3];
    if (name != "PINHOLE") {
      d.k1 = p[4];
      d.k2 = p[5];
      d.p1 = p[6];
      d.p2 = p[7];
    }
    if (name == "FULL_OPENCV") {
      d.k3 = p[8];
      d.k4 = p[9];
      d.k5 = p[10];
      d.k6 = p[11];
    }
  }
  camera.cx -= 0.5;
  camera.cy -= 0.5;
  if (const std::string problem = camera.Validate(); !problem.empty()) {
    throw FormatError(file, record, "invalid camera: " + problem);
  }
  return camera;
}

// A cameras.txt line; equal records share a CAMERA_ID when writing.
struct CameraRecord {
  const CameraModel* model;
  int width, height;
  std::vector<double> params;
  bool operator==(const CameraRecord&) const = default;
};

// Our camera -> the simplest COLMAP model that holds it (COLMAP's pixel
// centres).
CameraRecord FromPinhole(const PinholeCamera& c) {
  const Distortion& d = c.distortion;
  const double cx = c.cx + 0.5, cy = c.cy + 0.5;
  if (d.IsZero()) return {ModelByName("PINHOLE"), c.width, c.height, {c.fx, c.fy, cx, cy}};
  if (d.IsFisheye()) {
    return {ModelByName("OPENCV_FISHEYE"), c.width, c.height, {c.fx, c.fy, cx, cy, d.k1, d.k2, d.k3, d.k4}};
  }
  if (d.k3 == 0 && !d.IsRational()) {
    return {ModelByName("OPENCV"), c.width, c.height, {c.fx, c.fy, cx, cy, d.k1, d.k2, d.p1, d.p2}};
  }
  return {ModelByName("FULL_OPENCV"),
          c.width,
          c.height,
          {c.fx, c.fy, cx, cy, d.k1, d.k2, d.p1, d.p2, d.k3, d.k4, d.k5, d.k6}};
}

struct ColmapImage {
  uint64_t camera_id = 0;
  std::string name;
  Rigid3d cam_from_world;
  std::string record;  // for errors found after reading (unknown camera id)
};

struct ColmapModel {
  std::map<uint64_t, PinholeCamera> cameras;
  std::vector<ColmapImage> images;
  std::vector<Eigen::Vector3d> points;
  std::vector<Eigen::Vector3f> rgb;
};

Rigid3d PoseFromColmap(const Eigen::Vector4d& q, const Eigen::Vector3d& t, const std::string& file,
                       const std::string& record) {
  try {
    return CamFromWorldFromColmap(q, t);
  } catch (const std::invalid_argument& e) {
    throw FormatError(file, record, e.what());
  }
}

void AddCamera(ColmapModel* model, uint64_t id, const PinholeCamera& camera,
               const std::string& file, const std::string& record) {
  if (!model->cameras.emplace(id, camera).second) {
    throw FormatError(file, record, "duplicate CAMERA_ID " + std::to_string(id));
  }
}

// ---------------------------------------------------------------------------
// Binary.

class BinaryReader {
 public:
  explicit BinaryReader(const std::string& path) : path_(path), in_(path, std::ios::binary) {
    if (!in_) throw FormatError(path, "file", "cannot be opened for reading");
    std::error_code error;
    remaining_ = fs::file_size(path, error);
    if (error) throw FormatError(path, "file", "cannot get size: " + error.message());
  }

  // Names the record being read in errors, e.g. "image record 12".
  void set_record(std::string record) { record_ = std::move(record); }
  const std::string& record() const { return record_; }

  template <typename T>
  T Read(const char* what) {
    T value;
    Bytes(&value, sizeof(T), what);
    return value;
  }

  // A count of records of at least min_record_bytes each; throws before the
  // caller allocates if the rest of the file cannot hold them.
  uint64_t ReadCount(const char* what, uint64_t min_record_bytes) {
    const uint64_t count = Read<uint64_t>(what);
    if (count > remaining_ / min_record_bytes) {
      Fail(std::string(what) + " is " + std::to_string(count) + " but only " +
           std::to_string(remaining_) + " bytes remain (at least " +
           std::to_string(min_record_bytes) + " per entry): corrupt or truncated file");
    }
    return count;
  }

  std::string ReadString(const char* what) {
    std::string text;
    for (char c = Read<char>(what); c != '\0'; c = Read<char>(what)) text.push_back(c);
    return text;
  }

  void Skip(uint64_t bytes, const char* what) {
    if (bytes > remaining_) Truncated(what);
    in_.seekg(std::streamoff(bytes), std::ios::cur);
    remaining_ -= bytes;
  }

  void ExpectEnd() {
    set_record("end of file");
    if (remaining_ != 0) Fail(std::to_string(remaining_) + " unexpected trailing bytes");
  }

  [[noreturn]] void Fail(const std::string& message) const {
    throw FormatError(path_, record_, message);
  }

 private:
  void Bytes(void* out, uint64_t size, const char* what) {
    if (size > remaining_) Truncated(what);
    in_.read(static_cast<char*>(out), std::streamsize(size));
    if (!in_) Fail(std::string("read error at ") + what);
    remaining_ -= size;
  }
  [[noreturn]] void Truncated(const char* what) const {
    Fail(std::string("file truncated while reading ") + what);
  }

  std::string path_;
  std::ifstream in_;
  uint64_t remaining_ = 0;
  std::string record_ = "header";
};

std::string Record(const char* kind, uint64_t index) {
  return std::string(kind) + " record " + std::to_string(index);
}

// Per camera: camera_id u32, model_id i32, width u64, height u64, params f64[].
void ReadCamerasBinary(const std::string& path, ColmapModel* model) {
  constexpr uint64_t kMinCameraBytes = 4 + 4 + 8 + 8;
  BinaryReader in(path);
  const uint64_t count = in.ReadCount("number of cameras", kMinCameraBytes);
  for (uint64_t i = 0; i < count; ++i) {
    in.set_record(Record("camera", i));
    const uint32_t id = in.Read<uint32_t>("CAMERA_ID");
    const int32_t model_id = in.Read<int32_t>("MODEL_ID");
    const uint64_t width = in.Read<uint64_t>("WIDTH");
    const uint64_t height = in.Read<uint64_t>("HEIGHT");
    const CameraModel* camera_model = ModelById(model_id);
    if (camera_model == nullptr) in.Fail("unknown camera model id " + std::to_string(model_id));
    CheckSupported(*camera_model, path, in.record());
    std::vector<double> params(camera_model->num_params);
    for (double& p : params) p = in.Read<double>("PARAMS");
    AddCamera(model, id, ToPinhole(*camera_model, width, height, params, path, in.record()), path,
              in.record());
  }
  in.ExpectEnd();
}

// Per image: image_id u32, qvec f64[4], tvec f64[3], camera_id u32, name
// (NUL-terminated), num_points2D u64, then (x f64, y f64, point3D_id u64)[].
void ReadImagesBinary(const std::string& path, ColmapModel* model) {
  constexpr uint64_t kMinImageBytes = 4 + 4 * 8 + 3 * 8 + 4 + 1 + 8;
  constexpr uint64_t kPoint2DBytes = 2 * 8 + 8;
  BinaryReader in(path);
  const uint64_t count = in.ReadCount("number of images", kMinImageBytes);
  model->images.reserve(count);
  for (uint64_t i = 0; i < count; ++i) {
    in.set_record(Record("image", i));
    ColmapImage image;
    in.Read<uint32_t>("IMAGE_ID");
    Eigen::Vector4d q;
    Eigen::Vector3d t;
    for (int k = 0; k < 4; ++k) q[k] = in.Read<double>("QVEC");
    for (int k = 0; k < 3; ++k) t[k] = in.Read<double>("TVEC");
    image.camera_id = in.Read<uint32_t>("CAMERA_ID");
    image.name = in.ReadString("NAME");
    image.record = in.record() + " (" + image.name + ")";
    image.cam_from_world = PoseFromColmap(q, t, path, image.record);
    const uint64_t num_points2D = in.ReadCount("number of 2D points", kPoint2DBytes);
    in.Skip(num_points2D * kPoint2DBytes, "POINTS2D");
    model->images.push_back(std::move(image));
  }
  in.ExpectEnd();
}

// Per point: point3D_id u64, xyz f64[3], rgb u8[3], error f64, track_length
// u64, then (image_id u32, point2D_idx u32)[].
void ReadPointsBinary(const std::string& path, ColmapModel* model) {
  constexpr uint64_t kMinPointBytes = 8 + 3 * 8 + 3 + 8 + 8;
  constexpr uint64_t kTrackElementBytes = 4 + 4;
  BinaryReader in(path);
  const uint64_t count = in.ReadCount("number of points", kMinPointBytes);
  model->points.reserve(count);
  model->rgb.reserve(count);
  for (uint64_t i = 0; i < count; ++i) {
    in.set_record(Record("point", i));
    in.Read<uint64_t>("POINT3D_ID");
    Eigen::Vector3d xyz;
    for (int k = 0; k < 3; ++k) xyz[k] = in.Read<double>("XYZ");
    if (!xyz.allFinite()) in.Fail("non-finite XYZ");
    Eigen::Vector3f rgb;
    for (int k = 0; k < 3; ++k) rgb[k] = in.Read<uint8_t>("RGB") / 255.f;
    in.Read<double>("ERROR");
    const uint64_t track_length = in.ReadCount("track length", kTrackElementBytes);
    in.Skip(track_length * kTrackElementBytes, "TRACK");
    model->points.push_back(xyz);
    model->rgb.push_back(rgb);
  }
  in.ExpectEnd();
}

// ---------------------------------------------------------------------------
// Text.

// One line split at whitespace, with typed access that names the line.
class TextLine {
 public:
  TextLine(const std::string& path, int line_number, const std::string& text)
      : path_(path), field_("line " + std::to_string(line_number)), text_(text) {
    std::size_t pos = 0;
    while ((pos = text_.find_first_not_of(" \t\r", pos)) != std::string::npos) {
      const std::size_t end = std::min(text_.find_first_of(" \t\r", pos), text_.size());
      starts_.push_back(pos);
      tokens_.push_back(text_.substr(pos, end - pos));
      pos = end;
    }
  }

  std::size_t size() const { return tokens_.size(); }
  const std::string& field() const { return field_; }
  const std::string& Token(std::size_t i) const { return tokens_.at(i); }
  // The text from token i to the end of the line (file names with spaces).
  std::string Rest(std::size_t i) const {
    std::string rest = text_.substr(starts_.at(i));
    rest.erase(rest.find_last_not_of(" \t\r") + 1);
    return rest;
  }

  void ExpectAtLeast(std::size_t n, const char* layout) const {
    if (size() < n) {
      Fail("expected " + std::string(layout) + ", got " + std::to_string(size()) + " fields");
    }
  }

  double Double(std::size_t i, const char* what) const {
    const std::string& token = Token(i);
    double value = 0;
    const auto [end, error] = std::from_chars(token.data(), token.data() + token.size(), value);
    if (error != std::errc() || end != token.data() + token.size() || !std::isfinite(value)) {
      Fail(std::string(what) + " \"" + token + "\" is not a finite number");
    }
    return value;
  }

  uint64_t Unsigned(std::size_t i, const char* what) const {
    const std::string& token = Token(i);
    uint64_t value = 0;
    const auto [end, error] = std::from_chars(token.data(), token.data() + token.size(), value);
    if (error != std::errc() || end != token.data() + token.size()) {
      Fail(std::string(what) + " \"" + token + "\" is not a non-negative integer");
    }
    return value;
  }

  [[noreturn]] void Fail(const std::string& message) const {
    throw FormatError(path_, field_, message);
  }

 private:
  std::string path_;
  std::string field_;
  std::string text_;
  std::vector<std::string> tokens_;
  std::vector<std::size_t> starts_;
};

// Calls on_line for every line that is not blank or a comment. on_line gets
// the stream to read follow-up lines that may be blank (images.txt).
template <typename OnLine>
void ForEachDataLine(const std::string& path, OnLine on_line) {
  std::ifstream in(path);
  if (!in) throw FormatError(path, "file", "cannot be opened for reading");
  std::string text;
  int line_number = 0;
  while (std::getline(in, text)) {
    ++line_number;
    const TextLine line(path, line_number, text);
    if (line.size() == 0 || line.Token(0)[0] == '#') continue;
    on_line(line, in, &line_number);
  }
  if (in.bad()) throw FormatError(path, "file", "read error");
}

// CAMERA_ID MODEL WIDTH HEIGHT PARAMS[]
void ReadCamerasText(const std::string& path, ColmapModel* model) {
  ForEachDataLine(path, [&](const TextLine& line, std::istream&, int*) {
    line.ExpectAtLeast(4, "CAMERA_ID MODEL WIDTH HEIGHT PARAMS[]");
    const uint64_t id = line.Unsigned(0, "CAMERA_ID");
    const CameraModel* camera_model = ModelByName(line.Token(1));
    if (camera_model == nullptr) {
      line.Fail("unknown camera model \"" + line.Token(1) + "\" (supported: " + kSupportedModels +
                ")");
    }
    CheckSupported(*camera_model, path, line.field());
    if (line.size() != 4 + std::size_t(camera_model->num_params)) {
      line.Fail(std::string(camera_model->name) + " takes " +
                std::to_string(camera_model->num_params) + " parameters, got " +
                std::to_string(line.size() - 4));
    }
    std::vector<double> params;
    for (std::size_t i = 4; i < line.size(); ++i) params.push_back(line.Double(i, "parameter"));
    const PinholeCamera camera = ToPinhole(*camera_model, line.Unsigned(2, "WIDTH"),
                                           line.Unsigned(3, "HEIGHT"), params, path, line.field());
    AddCamera(model, id, camera, path, line.field());
  });
}

// Two lines per image: IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME, then
// POINTS2D[] as (X Y POINT3D_ID) triples, possibly empty. The points are
// checked but not kept.
void ReadImagesText(const std::string& path, ColmapModel* model) {
  ForEachDataLine(path, [&](const TextLine& line, std::istream& in, int* line_number) {
    line.ExpectAtLeast(10, "IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME");
    line.Unsigned(0, "IMAGE_ID");
    const Eigen::Vector4d q(line.Double(1, "QW"), line.Double(2, "QX"), line.Double(3, "QY"),
                            line.Double(4, "QZ"));
    const Eigen::Vector3d t(line.Double(5, "TX"), line.Double(6, "TY"), line.Double(7, "TZ"));
    ColmapImage image;
    image.camera_id = line.Unsigned(8, "CAMERA_ID");
    image.name = line.Rest(9);
    image.record = line.field() + " (" + image.name + ")";
    image.cam_from_world = PoseFromColmap(q, t, path, image.record);

    std::string points_text;
    std::getline(in, points_text);  // absent at the end of the file: no points
    ++*line_number;
    const TextLine points(path, *line_number, points_text);
    if (points.size() % 3 != 0) {
      points.Fail("POINTS2D has " + std::to_string(points.size()) +
                  " values, not a multiple of 3 (X Y POINT3D_ID)");
    }
    for (std::size_t i = 0; i < points.size(); i += 3) {
      points.Double(i, "X");
      points.Double(i + 1, "Y");
      // POINT3D_ID is -1 for an observation without a 3D point.
      if (points.Token(i + 2) != "-1") points.Unsigned(i + 2, "POINT3D_ID");
    }
    model->images.push_back(std::move(image));
  });
}

// POINT3D_ID X Y Z R G B ERROR TRACK[] as (IMAGE_ID POINT2D_IDX) pairs.
void ReadPointsText(const std::string& path, ColmapModel* model) {
  ForEachDataLine(path, [&](const TextLine& line, std::istream&, int*) {
    line.ExpectAtLeast(8, "POINT3D_ID X Y Z R G B ERROR TRACK[]");
    line.Unsigned(0, "POINT3D_ID");
    const Eigen::Vector3d xyz(line.Double(1, "X"), line.Double(2, "Y"), line.Double(3, "Z"));
    Eigen::Vector3f rgb;
    for (int k = 0; k < 3; ++k) {
      const uint64_t value = line.Unsigned(4 + k, "colour");
      if (value > 255) line.Fail("colour " + std::to_string(value) + " is above 255");
      rgb[k] = value / 255.f;
    }
    line.Double(7, "ERROR");
    if ((line.size() - 8) % 2 != 0) line.Fail("TRACK must hold (IMAGE_ID POINT2D_IDX) pairs");
    for (std::size_t i = 8; i < line.size(); ++i) line.Unsigned(i, "TRACK element");
    model->points.push_back(xyz);
    model->rgb.push_back(rgb);
  });
}

// ---------------------------------------------------------------------------

// <folder>/<stem>.bin, else <folder>/<stem>.txt; empty if neither exists.
std::optional<std::string> ModelFile(const fs::path& folder, const std::string& stem) {
  for (const char* extension : {".bin", ".txt"}) {
    const fs::path path = folder / (stem + extension);
    if (fs::is_regular_file(path)) return path.string();
  }
  return std::nullopt;
}

void ReadModelFile(const fs::path& folder, const std::string& stem, ColmapModel* model,
                   void (*read_binary)(const std::string&, ColmapModel*),
                   void (*read_text)(const std::string&, ColmapModel*)) {
  const std::optional<std::string> path = ModelFile(folder, stem);
  if (!path) {
    throw FormatError((folder / stem).string() + ".{bin,txt}", "file", "not found");
  }
  (fs::path(*path).extension() == ".bin" ? read_binary : read_text)(*path, model);
}

// Image names are relative to the image folder COLMAP was run on, which is
// not part of the model. Try the usual layouts (<project>/images next to
// <project>/sparse/0) and keep the first one where the first image exists.
fs::path ImageRoot(const fs::path& folder, const std::vector<ColmapImage>& images) {
  if (images.empty()) return folder;
  const fs::path candidates[] = {folder / "images", folder / ".." / "images",
                                 folder / ".." / ".." / "images", folder};
  for (const fs::path& root : candidates) {
    if (fs::exists(root / images.front().name)) return root.lexically_normal();
  }
  return folder;
}

// The shortest text that reads back as the same double (0.005, not
// 0.0050000000000000001).
std::string Num(double x) {
  char text[32];
  const auto result = std::to_chars(text, text + sizeof(text), x);
  return std::string(text, result.ptr);
}

// Opens path, lets write fill it and checks that everything reached the disk.
template <typename Write>
void WriteTextFile(const std::string& path, const Write& write) {
  std::ofstream out(path, std::ios::trunc);
  if (!out) throw FormatError(path, "file", "cannot be opened for writing");
  write(out);
  out.close();
  if (!out) throw FormatError(path, "file", "write failed");
}

}  // namespace

CameraSet ReadColmapModel(const std::string& folder) {
  if (!fs::is_directory(folder)) throw FormatError(folder, "folder", "is not a folder");
  ColmapModel model;
  ReadModelFile(folder, "cameras", &model, ReadCamerasBinary, ReadCamerasText);
  ReadModelFile(folder, "images", &model, ReadImagesBinary, ReadImagesText);
  // Some exporters write no points; the cameras are still usable.
  if (ModelFile(folder, "points3D")) {
    ReadModelFile(folder, "points3D", &model, ReadPointsBinary, ReadPointsText);
  }

  const fs::path image_root = ImageRoot(folder, model.images);
  const std::string images_file = *ModelFile(folder, "images");
  CameraSet set;
  set.images.reserve(model.images.size());
  for (const ColmapImage& image : model.images) {
    const auto camera = model.cameras.find(image.camera_id);
    if (camera == model.cameras.end()) {
      throw FormatError(
          images_file, image.record,
          "CAMERA_ID " + std::to_string(image.camera_id) + " is not in the cameras file");
    }
    set.images.push_back({image.name, (image_root / image.name).lexically_normal().string(),
                          camera->second, image.cam_from_world});
  }
  set.points3D_in_world = std::move(model.points);
  set.points3D_rgb = std::move(model.rgb);
  return set;
}

// Identical cameras share one CAMERA_ID; points get no tracks (error 0).
void WriteColmapModelText(const std::string& folder, const CameraSet& set) {
  if (!set.points3D_rgb.empty() && set.points3D_rgb.size() != set.points3D_in_world.size()) {
    throw std::invalid_argument("WriteColmapModelText: " + std::to_string(set.points3D_rgb.size()) +
                                " colours for " + std::to_string(set.points3D_in_world.size()) +
                                " points");
  }
  std::vector<CameraRecord> cameras;
  std::vector<std::size_t> camera_index;  // per image, into cameras
  for (std::size_t i = 0; i < set.images.size(); ++i) {
    const PosedImage& image = set.images[i];
    if (const std::string problem = image.camera.Validate(); !problem.empty()) {
      throw std::invalid_argument("WriteColmapModelText: image " + std::to_string(i) + ": " +
                                  problem);
    }
    if (image.name.empty() || image.name.find('\n') != std::string::npos) {
      throw std::invalid_argument("WriteColmapModelText: image " + std::to_string(i) +
                                  " needs a one-line name");
    }
    if (!image.cam_from_world.rotation.coeffs().allFinite() ||
        !image.cam_from_world.translation.allFinite()) {
      throw std::invalid_argument("WriteColmapModelText: non-finite pose for " + image.name);
    }
    CameraRecord camera = FromPinhole(image.camera);
    const std::size_t index = std::find(cameras.begin(), cameras.end(), camera) - cameras.begin();
    if (index == cameras.size()) cameras.push_back(std::move(camera));
    camera_index.push_back(index);
  }

  std::error_code error;
  fs::create_directories(folder, error);
  if (error) throw FormatError(folder, "folder", "cannot be created: " + error.message());

  WriteTextFile((fs::path(folder) / "cameras.txt").string(), [&](std::ostream& out) {
    out << "# Camera list with one line of data per camera:\n"
        << "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n"
        << "# Number of cameras: " << cameras.size() << "\n";
    for (std::size_t i = 0; i < cameras.size(); ++i) {
      const CameraRecord& camera = cameras[i];
      out << i + 1 << ' ' << camera.model->name << ' ' << camera.width << ' ' << camera.height;
      for (const double p : camera.params) out << ' ' << Num(p);
      out << '\n';
    }
  });

  WriteTextFile((fs::path(folder) / "images.txt").string(), [&](std::ostream& out) {
    out << "# Image list with two lines of data per image:\n"
        << "#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME\n"
        << "#   POINTS2D[] as (X, Y, POINT3D_ID)\n"
        << "# Number of images: " << set.images.size() << ", mean observations per image: 0\n";
    for (std::size_t i = 0; i < set.images.size(); ++i) {
      Eigen::Vector4d q;
      Eigen::Vector3d t;
      ToColmap(set.images[i].cam_from_world, &q, &t);
      out << i + 1;
      for (int k = 0; k < 4; ++k) out << ' ' << Num(q[k]);
      for (int k = 0; k < 3; ++k) out << ' ' << Num(t[k]);
      out << ' ' << camera_index[i] + 1 << ' ' << set.images[i].name << "\n\n";
    }
  });

  WriteTextFile((fs::path(folder) / "points3D.txt").string(), [&](std::ostream& out) {
    out << "# 3D point list with one line of data per point:\n"
        << "#   POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[] as (IMAGE_ID, POINT2D_IDX)\n"
        << "# Number of points: " << set.points3D_in_world.size() << ", mean track length: 0\n";
    for (std::size_t i = 0; i < set.points3D_in_world.size(); ++i) {
      const Eigen::Vector3d& p = set.points3D_in_world[i];
      // No colour given: mid grey.
      const Eigen::Vector3f rgb =
          set.points3D_rgb.empty() ? Eigen::Vector3f::Constant(0.5f) : set.points3D_rgb[i];
      out << i + 1 << ' ' << Num(p.x()) << ' ' << Num(p.y()) << ' ' << Num(p.z());
      for (int k = 0; k < 3; ++k) {
        out << ' ' << std::lround(std::clamp(rgb[k], 0.f, 1.f) * 255.f);
      }
      out << " 0\n";
    }
  });
}

}  // namespace ugs
