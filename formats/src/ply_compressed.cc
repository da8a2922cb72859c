// PlayCanvas / SuperSplat "compressed PLY": per 256-splat chunk the bounds of
// position, log scale and (optionally) colour; per splat four bit-packed
// uint32; optionally an "sh" element of uchar f_rest_*. The decode follows
// playcanvas/splat-transform src/lib/readers/decompress-ply.ts (the tool that
// also writes the format, see writers/compressed-chunk.ts) and the engine's
// gsplat-compressed-data.js, value for value.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <iterator>
#include <string>

#include "ply_header.h"
#include "ugs/formats/error.h"
#include "ugs/formats/splat_io.h"

namespace ugs {
namespace {

constexpr std::size_t kSplatsPerChunk = 256;

// Chunk record layout, as in the engine: 12 or 18 floats.
constexpr const char* kChunkBounds[] = {"min_x",       "min_y",       "min_z",       "max_x",
                                        "max_y",       "max_z",       "min_scale_x", "min_scale_y",
                                        "min_scale_z", "max_scale_x", "max_scale_y", "max_scale_z"};
constexpr const char* kChunkColours[] = {"min_r", "min_g", "min_b", "max_r", "max_g", "max_b"};
constexpr std::size_t kChunkFloats = 18;

enum PackedField { kPosition, kRotation, kScale, kColor, kNumPacked };
constexpr const char* kPackedNames[kNumPacked] = {"packed_position", "packed_rotation",
                                                  "packed_scale", "packed_color"};

// Opacities are stored as 8-bit alpha, so 0 and 255 occur; their exact logits
// are -inf and +inf, which no renderer or optimiser survives. Clamping to
// [1e-6, 1 - 1e-6] (logit +-13.8) changes the opacity by at most 1e-6, far
// below the 1/255 quantisation step (the engine clamps the logit to +-40 for
// the same reason).
constexpr double kOpacityEpsilon = 1e-6;

struct Layout {
  const ply::Element* chunk = nullptr;
  const ply::Element* vertex = nullptr;
  const ply::Element* sh = nullptr;  // optional
  bool chunk_colours = false;
  int sh_degree = 0;
  const ply::Property* packed[kNumPacked] = {};
};

const ply::Element& RequireElement(const ply::Header& header, const char* name,
                                   const std::string& file) {
  const ply::Element* element = header.Find(name);
  if (element == nullptr) {
    throw FormatError(file, std::string("element ") + name,
                      "missing (a compressed PLY has elements chunk, vertex and optionally sh)");
  }
  return *element;
}

void CheckChunkElement(const ply::Element& chunk, Layout& layout, const std::string& file) {
  for (const char* name : kChunkBounds) {
    if (chunk.Find(name) == nullptr) {
      throw FormatError(file, std::string("element chunk property ") + name,
                        "required property is missing");
    }
  }
  int colours = 0;
  for (const char* name : kChunkColours) colours += chunk.Find(name) != nullptr;
  if (colours != 0 && colours != 6) {
    for (const char* name : kChunkColours) {
      if (chunk.Find(name) == nullptr) {
        throw FormatError(
            file, std::string("element chunk property ") + name,
            "missing while other colour bounds are present (need all of min_r..max_b or none)");
      }
    }
  }
  layout.chunk_colours = colours == 6;
}

void CheckVertexElement(const ply::Element& vertex, Layout& layout, const std::string& file) {
  for (int f = 0; f < kNumPacked; ++f) {
    const ply::Property* property = vertex.Find(kPackedNames[f]);
    if (property == nullptr) {
      throw FormatError(file, std::string("element vertex property ") + kPackedNames[f],
                        "required property is missing");
    }
    // The fields are bit patterns: only a 32-bit integer type preserves them.
    if (property->type != ply::ScalarType::kUint32 && property->type != ply::ScalarType::kInt32) {
      throw FormatError(file, ply::FieldName(vertex, *property),
                        std::string("must be uint (32-bit packed bits) but is ") +
                            ply::ScalarTypeName(property->type));
    }
    layout.packed[f] = property;
  }
}

void CheckShElement(const ply::Element& sh, Layout& layout, const std::string& file) {
  if (sh.count != layout.vertex->count) {
    throw FormatError(file, "element sh",
                      std::to_string(sh.count) + " records but element vertex has " +
                          std::to_string(layout.vertex->count));
  }
  const std::size_t count = sh.properties.size();
  for (int degree = 1; degree <= 3; ++degree) {
    if (count == 3 * static_cast<std::size_t>(NumShCoefficients(degree) - 1))
      layout.sh_degree = degree;
  }
  if (layout.sh_degree == 0) {
    throw FormatError(
        file, "element sh",
        std::to_string(count) + " properties; expected 9, 24 or 45 f_rest_* (SH degree 1..3)");
  }
  for (std::size_t j = 0; j < count; ++j) {
    const std::string name = "f_rest_" + std::to_string(j);
    const ply::Property* property = sh.Find(name);
    if (property == nullptr)
      throw FormatError(file, "element sh property " + name, "required property is missing");
    if (property->type != ply::ScalarType::kUint8) {
      throw FormatError(file, ply::FieldName(sh, *property),
                        std::string("must be uchar but is ") + ply::ScalarTypeName(property->type));
    }
  }
}

Layout CheckLayout(const ply::Header& header, const std::string& file) {
  Layout layout;
  layout.chunk = &RequireElement(header, "chunk", file);
  layout.vertex = &RequireElement(header, "vertex", file);
  CheckChunkElement(*layout.chunk, layout, file);
  CheckVertexElement(*layout.vertex, layout, file);
  const std::uint64_t expected_chunks =
      (layout.vertex->count + kSplatsPerChunk - 1) / kSplatsPerChunk;
  if (layout.chunk->count != expected_chunks) {
    throw FormatError(file, "element chunk",
                      std::to_string(layout.chunk->count) + " chunks but " +
                          std::to_string(layout.vertex->count) + " vertices need " +
                          std::to_string(expected_chunks) + " (256 per chunk)");
  }
  layout.sh = header.Find("sh");
  if (layout.sh != nullptr) CheckShElement(*layout.sh, layout, file);
  return layout;
}

// The chunk bounds as 18 floats per chunk (colour bounds 0..1 when absent, so
// the lerp below is the identity), each checked to be finite and plausible.
std::vector<float> ReadChunks(const ply::ElementData& data, const Layout& layout,
                              const ply::Header& header, const std::string& file) {
  const ply::Element& element = *layout.chunk;
  const ply::Property* properties[kChunkFloats] = {};
  for (std::size_t b = 0; b < kChunkFloats; ++b) {
    if (b < 12 || layout.chunk_colours)
      properties[b] = element.Find(b < 12 ? kChunkBounds[b] : kChunkColours[b - 12]);
  }
  std::vector<float> chunks(data.count * kChunkFloats);
  for (std::size_t c = 0; c < data.count; ++c) {
    for (std::size_t b = 0; b < kChunkFloats; ++b) {
      if (properties[b] == nullptr) {
        chunks[c * kChunkFloats + b] = b < 15 ? 0.0f : 1.0f;
        continue;
      }
      const double value = ply::ReadProperty<double>(data, c, *properties[b]);
      if (!(std::fabs(value) <= ply::kMaxPlausibleMagnitude)) {
        throw FormatError(file, ply::FieldName(element, *properties[b]),
                          "value " + std::to_string(value) + " at chunk " + std::to_string(c) +
                              " is " + (std::isfinite(value) ? "implausibly large" : "not finite") +
                              ply::ByteOrderHint(header.format));
      }
      chunks[c * kChunkFloats + b] = static_cast<float>(value);
    }
  }
  return chunks;
}

double UnpackUnorm(std::uint32_t value, int bits) {
  const std::uint32_t max = (1u << bits) - 1;
  return static_cast<double>(value & max) / max;
}

double Lerp(double a, double b, double t) { return a * (1 - t) + b * t; }

// 11-10-11 bits (x in the top bits), each lerped in [lo, hi].
void Unpack111011(std::uint32_t value, const float* lo, const float* hi, float* out) {
  out[0] = static_cast<float>(Lerp(lo[0], hi[0], UnpackUnorm(value >> 21, 11)));
  out[1] = static_cast<float>(Lerp(lo[1], hi[1], UnpackUnorm(value >> 11, 10)));
  out[2] = static_cast<float>(Lerp(lo[2], hi[2], UnpackUnorm(value, 11)));
}

// "Smallest three": the top 2 bits index the largest component of
// (rot_0, rot_1, rot_2, rot_3) = (w, x, y, z); the other three follow in that
// order, 10 bits each, in [-1/sqrt(2), 1/sqrt(2)]. The writer makes the
// largest component positive, so it is recovered as sqrt(1 - |rest|^2).
void UnpackRotation(std::uint32_t value, float* wxyz) {
  const double norm = 1.0 / (std::sqrt(2.0) * 0.5);
  const double a = (UnpackUnorm(value >> 20, 10) - 0.5) * norm;
  const double b = (UnpackUnorm(value >> 10, 10) - 0.5) * norm;
  const double c = (UnpackUnorm(value, 10) - 0.5) * norm;
  const double m = std::sqrt(std::max(0.0, 1.0 - (a * a + b * b + c * c)));
  const std::uint32_t largest = value >> 30;
  const double rest[3] = {a, b, c};
  for (std::uint32_t i = 0, r = 0; i < 4; ++i) {
    wxyz[i] = static_cast<float>(i == largest ? m : rest[r++]);
  }
}

// 8-8-8-8 bits, r in the top byte and alpha in the lowest.
void UnpackColor(std::uint32_t value, const float* chunk, float* f_dc, float* opacity_logit) {
  for (int c = 0; c < 3; ++c) {
    const double rgb = Lerp(chunk[12 + c], chunk[15 + c], UnpackUnorm(value >> (24 - 8 * c), 8));
    f_dc[c] = static_cast<float>((rgb - 0.5) / kShC0);
  }
  const double alpha = std::clamp(UnpackUnorm(value, 8), kOpacityEpsilon, 1.0 - kOpacityEpsilon);
  *opacity_logit = static_cast<float>(-std::log(1.0 / alpha - 1.0));
}

void DecodeVertices(const ply::ElementData& data, const Layout& layout,
                    const std::vector<float>& chunks, GaussianCloud& cloud) {
  const std::size_t k3 = 3 * static_cast<std::size_t>(cloud.num_sh_coefficients());
  for (std::size_t i = 0; i < data.count; ++i) {
    const float* chunk = chunks.data() + (i / kSplatsPerChunk) * kChunkFloats;
    std::uint32_t packed[kNumPacked];
    for (int f = 0; f < kNumPacked; ++f)
      packed[f] = ply::ReadProperty<std::uint32_t>(data, i, *layout.packed[f]);
    Unpack111011(packed[kPosition], chunk + 0, chunk + 3, cloud.means.data() + 3 * i);
    Unpack111011(packed[kScale], chunk + 6, chunk + 9, cloud.log_scales.data() + 3 * i);
    UnpackRotation(packed[kRotation], cloud.rotations.data() + 4 * i);
    UnpackColor(packed[kColor], chunk, cloud.sh.data() + i * k3, cloud.opacity_logits.data() + i);
  }
}

// The writer stores n = SH / 8 + 0.5 as trunc(n * 256) clamped to 0..255;
// splat-transform decodes a bucket to its centre, and the two clamped end
// buckets to the range ends -4 and 4.
float UnpackShByte(std::uint8_t v) {
  const double n = v == 0 ? 0.0 : v == 255 ? 1.0 : (v + 0.5) / 256.0;
  return static_cast<float>((n - 0.5) * 8.0);
}

// f_rest_j is channel-major as in the INRIA PLY: j = c * (K - 1) + (k - 1).
void DecodeSh(const ply::ElementData& data, GaussianCloud& cloud) {
  const std::size_t k = static_cast<std::size_t>(cloud.num_sh_coefficients());
  for (std::size_t j = 0; j < 3 * (k - 1); ++j) {
    const ply::Property& property = *data.element->Find("f_rest_" + std::to_string(j));
    const std::size_t c = j / (k - 1);
    const std::size_t coefficient = j % (k - 1) + 1;
    for (std::size_t i = 0; i < data.count; ++i) {
      cloud.sh[(i * k + coefficient) * 3 + c] =
          UnpackShByte(ply::ReadProperty<std::uint8_t>(data, i, property));
    }
  }
}

}  // namespace

GaussianCloud ReadCompressedPly(const std::string& path) {
  const ply::FileBytes bytes = ply::ReadFileBytes(path);
  const ply::Header header = ply::ParseHeader(bytes, path);
  const Layout layout = CheckLayout(header, path);
  const ply::Body body(header, bytes, path);  // checks counts against the file size
  const std::vector<float> chunks = ReadChunks(*body.Find("chunk"), layout, header, path);
  GaussianCloud cloud;
  cloud.sh_degree = layout.sh_degree;
  const ply::ElementData& vertices = *body.Find("vertex");
  cloud.resize(vertices.count);
  DecodeVertices(vertices, layout, chunks, cloud);
  if (layout.sh != nullptr) DecodeSh(*body.Find("sh"), cloud);
  return cloud;
}

}  // namespace ugs
