// Vanilla 3DGS PLY (INRIA, gsplat and most trainers): one "vertex" element
// whose scalar properties are the raw parameters, in whatever order the
// header declares.
#include <algorithm>
#include <bit>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <memory>
#include <sstream>

#include "ply_header.h"
#include "ugs/formats/error.h"
#include "ugs/formats/splat_io.h"

namespace ugs {
namespace {

constexpr const char* kRequired[] = {"x",      "y",       "z",       "f_dc_0",  "f_dc_1",
                                     "f_dc_2", "opacity", "scale_0", "scale_1", "scale_2",
                                     "rot_0",  "rot_1",   "rot_2",   "rot_3"};

// One file property copied to dst[i * dst_stride] for every Gaussian i.
struct Field {
  const ply::Property* property;
  float* dst;
  std::size_t dst_stride;
};

// SH degree from the f_rest_* properties: 3 * (K - 1) of them, numbered
// 0..3(K-1)-1 without gaps.
int ShDegreeFromRest(const ply::Element& vertex, const std::string& file) {
  std::size_t count = 0;
  for (const ply::Property& property : vertex.properties) {
    const std::string_view name = property.name;
    if (!name.starts_with("f_rest_")) continue;
    const std::string_view suffix = name.substr(7);
    unsigned index = 0;
    const auto [end, ec] = std::from_chars(suffix.data(), suffix.data() + suffix.size(), index);
    if (ec != std::errc() || end != suffix.data() + suffix.size()) {
      throw FormatError(file, ply::FieldName(vertex, property), "f_rest_ suffix is not a number");
    }
    ++count;
  }
  for (int degree = 0; degree <= 3; ++degree) {
    const std::size_t expected = 3 * static_cast<std::size_t>(NumShCoefficients(degree) - 1);
    if (count != expected) continue;
    for (std::size_t j = 0; j < expected; ++j) {
      if (vertex.Find("f_rest_" + std::to_string(j)) == nullptr) {
        throw FormatError(
            file, "element vertex property f_rest_" + std::to_string(j),
            "missing although " + std::to_string(count) + " f_rest_* properties exist");
      }
    }
    return degree;
  }
  throw FormatError(
      file, "element vertex properties f_rest_*",
      std::to_string(count) + " f_rest_* properties; expected 0, 9, 24 or 45 (SH degree 0..3)");
}

void CheckRequired(const ply::Element& vertex, const std::string& file) {
  for (const char* name : kRequired) {
    if (vertex.Find(name) != nullptr) continue;
    std::string message =
        "required property is missing (INRIA layout: x y z [nx ny nz] f_dc_0..2 "
        "f_rest_* opacity scale_0..2 rot_0..3)";
    if (vertex.Find("packed_position") != nullptr) {
      message +=
          "; this looks like a PlayCanvas compressed PLY: use ReadCompressedPly or ReadSplatFile";
    }
    throw FormatError(file, std::string("element vertex property ") + name, message);
  }
}

const ply::Property& Get(const ply::Element& vertex, const std::string& name) {
  return *vertex.Find(name);
}

std::vector<Field> PlanFields(const ply::Element& vertex, GaussianCloud& cloud) {
  const std::size_t k = static_cast<std::size_t>(cloud.num_sh_coefficients());
  std::vector<Field> fields;
  for (int d = 0; d < 3; ++d) {
    fields.push_back(
        {&Get(vertex, std::string(1, static_cast<char>('x' + d))), cloud.means.data() + d, 3});
    fields.push_back({&Get(vertex, "scale_" + std::to_string(d)), cloud.log_scales.data() + d, 3});
    fields.push_back({&Get(vertex, "f_dc_" + std::to_string(d)), cloud.sh.data() + d, 3 * k});
  }
  for (int d = 0; d < 4; ++d) {
    fields.push_back({&Get(vertex, "rot_" + std::to_string(d)), cloud.rotations.data() + d, 4});
  }
  fields.push_back({&Get(vertex, "opacity"), cloud.opacity_logits.data(), 1});
  // f_rest is channel-major in the file (index c * (K - 1) + (k - 1)) and
  // coefficient-major in GaussianCloud::sh.
  const std::size_t rest = 3 * (k - 1);
  for (std::size_t j = 0; j < rest; ++j) {
    const std::size_t c = j / (k - 1);
    const std::size_t coefficient = j % (k - 1) + 1;
    fields.push_back({&Get(vertex, "f_rest_" + std::to_string(j)),
                      cloud.sh.data() + coefficient * 3 + c, 3 * k});
  }
  // Visiting the properties in file order keeps the record reads sequential.
  std::sort(fields.begin(), fields.end(),
            [](const Field& a, const Field& b) { return a.property->offset < b.property->offset; });
  return fields;
}

[[noreturn]] void ThrowBadValue(const std::string& file, const ply::Header& header,
                                const ply::Property& property, std::size_t index, double value) {
  std::ostringstream message;
  message << "value " << value << " at vertex " << index << " is "
          << (std::isfinite(value) ? "implausibly large" : "not finite")
          << ply::ByteOrderHint(header.format);
  throw FormatError(file, "element vertex property " + property.name, message.str());
}

// kAllFloatNative: every field is float32 in this machine's byte order, so a
// plain 4-byte load replaces the per-value type switch.
template <bool kAllFloatNative>
void FillFields(const ply::ElementData& data, const std::vector<Field>& fields,
                const ply::Header& header, const std::string& file) {
  const std::size_t stride = data.element->stride;
  for (std::size_t i = 0; i < data.count; ++i) {
    const char* record = data.records + i * stride;
    for (const Field& field : fields) {
      const char* p = record + field.property->offset;
      // Checked in double so that a double beyond float range is reported
      // with its value rather than as inf.
      double value;
      if constexpr (kAllFloatNative) {
        float stored;
        std::memcpy(&stored, p, sizeof(float));
        value = stored;
      } else {
        value = ply::ReadScalar<double>(p, field.property->type, data.swap_bytes);
      }
      if (!(std::fabs(value) <= ply::kMaxPlausibleMagnitude))
        ThrowBadValue(file, header, *field.property, i, value);
      field.dst[i * field.dst_stride] = static_cast<float>(value);
    }
  }
}

struct FileCloser {
  void operator()(std::FILE* f) const { std::fclose(f); }
};

std::string InriaHeader(const GaussianCloud& cloud) {
  std::string header =
      "ply\nformat binary_little_endian 1.0\nelement vertex " + std::to_string(cloud.size()) + "\n";
  auto add = [&header](const std::string& name) { header += "property float " + name + "\n"; };
  for (const char* name : {"x", "y", "z", "nx", "ny", "nz", "f_dc_0", "f_dc_1", "f_dc_2"})
    add(name);
  for (int j = 0; j < 3 * (cloud.num_sh_coefficients() - 1); ++j)
    add("f_rest_" + std::to_string(j));
  for (const char* name :
       {"opacity", "scale_0", "scale_1", "scale_2", "rot_0", "rot_1", "rot_2", "rot_3"}) {
    add(name);
  }
  return header + "end_header\n";
}

void StoreFloatLe(float value, char* out) {
  std::memcpy(out, &value, sizeof(float));
  if constexpr (std::endian::native == std::endian::big) std::reverse(out, out + sizeof(float));
}

// The whole file: InriaHeader, then one record per Gaussian in its order.
ply::FileBytes InriaFile(const GaussianCloud& cloud) {
  const std::string header = InriaHeader(cloud);
  const std::size_t k = static_cast<std::size_t>(cloud.num_sh_coefficients());
  const std::size_t stride = 6 + 3 * k + 8;
  ply::FileBytes file(header.size() + cloud.size() * stride * sizeof(float));
  std::memcpy(file.data(), header.data(), header.size());
  char* out = file.data() + header.size();
  float record[6 + 3 * 16 + 8] = {};  // sized for SH degree 3; the normals stay zero
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const float* sh = cloud.sh.data() + i * k * 3;
    for (int d = 0; d < 3; ++d) record[d] = cloud.means[3 * i + d];
    for (int c = 0; c < 3; ++c) record[6 + c] = sh[c];
    for (std::size_t c = 0; c < 3; ++c) {
      for (std::size_t coefficient = 1; coefficient < k; ++coefficient) {
        record[9 + c * (k - 1) + coefficient - 1] = sh[coefficient * 3 + c];
      }
    }
    float* tail = record + 6 + 3 * k;
    tail[0] = cloud.opacity_logits[i];
    for (int d = 0; d < 3; ++d) tail[1 + d] = cloud.log_scales[3 * i + d];
    for (int d = 0; d < 4; ++d) tail[4 + d] = cloud.rotations[4 * i + d];
    for (std::size_t j = 0; j < stride; ++j) StoreFloatLe(record[j], out + j * sizeof(float));
    out += stride * sizeof(float);
  }
  return file;
}

}  // namespace

GaussianCloud ReadInriaPly(const std::string& path) {
  const ply::FileBytes bytes = ply::ReadFileBytes(path);
  const ply::Header header = ply::ParseHeader(bytes, path);
  const ply::Element* vertex = header.Find("vertex");
  if (vertex == nullptr)
    throw FormatError(path, "element vertex", "missing (no Gaussians in this PLY)");
  CheckRequired(*vertex, path);
  GaussianCloud cloud;
  cloud.sh_degree = ShDegreeFromRest(*vertex, path);
  const ply::Body body(header, bytes, path);  // checks counts against the file size
  const ply::ElementData& data = *body.Find("vertex");
  cloud.resize(data.count);
  const std::vector<Field> fields = PlanFields(*vertex, cloud);
  bool all_float_native = !data.swap_bytes;
  for (const Field& field : fields)
    all_float_native &= field.property->type == ply::ScalarType::kFloat32;
  if (all_float_native) {
    FillFields<true>(data, fields, header, path);
  } else {
    FillFields<false>(data, fields, header, path);
  }
  return cloud;
}

void WriteInriaPly(const std::string& path, const GaussianCloud& cloud) {
  if (const std::string problem = cloud.Validate(); !problem.empty()) {
    throw FormatError(path, "cloud", "refusing to write an invalid cloud: " + problem);
  }
  const ply::FileBytes bytes = InriaFile(cloud);
  std::unique_ptr<std::FILE, FileCloser> file(std::fopen(path.c_str(), "wb"));
  if (!file) throw FormatError(path, "file", std::string("cannot create: ") + std::strerror(errno));
  if (std::fwrite(bytes.data(), 1, bytes.size(), file.get()) != bytes.size() ||
      std::fclose(file.release()) != 0) {
    throw FormatError(path, "file", std::string("write failed: ") + std::strerror(errno));
  }
}

}  // namespace ugs
