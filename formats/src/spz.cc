// Niantic .spz, following nianticlabs/spz src/cc/load-spz.cc:
//  - versions 2 and 3: the whole file is one gzip stream holding a 16-byte
//    header and then the attribute arrays;
//  - version 4: a plain 32-byte header, a table of contents and one zstd
//    stream per attribute array.
// The arrays are, per point: positions (3 x 24-bit fixed point), alphas (u8),
// colours (3 x u8), scales (3 x u8), rotations (v2: 3 x u8, v3+: 4 x u8
// smallest-three) and SH (dim x 3 x u8, colour channel innermost).
#include <zlib.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <string>
#include <string_view>
#include <vector>
#include <zstd.h>

#include "ply_header.h"
#include "ugs/formats/error.h"
#include "ugs/formats/splat_io.h"

namespace ugs {
namespace {

constexpr std::uint32_t kMagic = 0x5053474e;  // "NGSP" little-endian
constexpr std::size_t kLegacyHeaderBytes = 16;
constexpr std::size_t kNgspHeaderBytes = 32;
constexpr std::size_t kTocEntryBytes = 16;
constexpr int kMaxFractionalBits = 23;  // a 24-bit signed value keeps >= 1 integer bit
constexpr std::uint8_t kFlagAntialiased = 0x1;
constexpr std::uint8_t kFlagHasExtensions = 0x2;

// Bounds on how many decompressed bytes a file of a given size can produce,
// to reject absurd point counts before allocating: deflate cannot exceed
// about 1032:1; for zstd the reference loader uses 1024:1.
constexpr std::uint64_t kMaxDeflateRatio = 1032;
constexpr std::uint64_t kMaxZstdRatio = 1024;
// And an absolute cap on the decompressed attribute arrays, whatever the
// file's size: 4 GiB is 60 million SH-3 points, beyond any scene we map.
constexpr std::uint64_t kMaxPayloadBytes = std::uint64_t{4} << 30;

// Colours are stored as 0.5 + 0.15 * f_dc (load-spz.cc colorScale), not with
// the SH C0 constant 0.282: the narrower scale leaves room for DC values
// outside [0, 1] that the higher bands bring back into range.
constexpr float kColorScale = 0.15f;

// spz stores RUB axes (x right, y up, z back: OpenGL / three.js); the INRIA
// PLY, and hence GaussianCloud, uses RDF (x right, y down, z forward: OpenCV /
// COLMAP). The reference loader converts on request (UnpackOptions.to = RDF)
// by flipping y and z, a 180-degree rotation about x. These are its
// coordinateConverter(RUB, RDF) signs: positions, quaternion x y z, and the
// 15 SH coefficients of bands 1..3 (band l changes sign like its polynomial).
constexpr float kFlipPosition[3] = {1, -1, -1};
constexpr float kFlipQuaternionXyz[3] = {1, -1, -1};
constexpr float kFlipSh[15] = {-1, -1, 1, -1, 1, 1, -1, 1, -1, 1, -1, -1, 1, -1, 1};

struct Header {
  std::uint32_t version = 0;
  std::uint32_t num_points = 0;
  int sh_degree = 0;
  int fractional_bits = 0;
  std::uint8_t flags = 0;
};

// Bytes of each attribute array, in file order.
struct ArraySizes {
  std::size_t positions, alphas, colors, scales, rotations, sh;
  std::size_t Total() const { return positions + alphas + colors + scales + rotations + sh; }
};

ArraySizes SizesFor(const Header& header) {
  const std::size_t n = header.num_points;
  const std::size_t rest = static_cast<std::size_t>(NumShCoefficients(header.sh_degree) - 1);
  return {9 * n, n, 3 * n, 3 * n, (header.version >= 3 ? 4 : 3) * n, rest * 3 * n};
}

std::uint32_t LoadLe32(const unsigned char* p) {
  return std::uint32_t{p[0]} | std::uint32_t{p[1]} << 8 | std::uint32_t{p[2]} << 16 |
         std::uint32_t{p[3]} << 24;
}

// The fields both header layouts share (the first 15 bytes).
Header ParseCommonHeader(const unsigned char* p, const std::string& file) {
  if (LoadLe32(p) != kMagic) {
    throw FormatError(file, "magic",
                      "decompressed data does not start with \"NGSP\" (not an .spz file)");
  }
  Header header;
  header.version = LoadLe32(p + 4);
  header.num_points = LoadLe32(p + 8);
  header.sh_degree = p[12];
  header.fractional_bits = p[13];
  header.flags = p[14];
  if (header.num_points > std::numeric_limits<std::int32_t>::max()) {
    throw FormatError(file, "numPoints",
                      std::to_string(header.num_points) + " is absurd (>= 2^31)");
  }
  if (header.sh_degree > 3) {
    throw FormatError(
        file, "shDegree",
        "unsupported SH degree " + std::to_string(header.sh_degree) + " (supported: 0..3)");
  }
  if (header.fractional_bits > kMaxFractionalBits) {
    throw FormatError(file, "fractionalBits",
                      std::to_string(header.fractional_bits) + " is out of range 0..23");
  }
  if (header.flags & kFlagHasExtensions) {
    // Extensions may change how the data was packed (SH quantisation range,
    // storage axes); ignoring them could decode wrong values silently.
    throw FormatError(file, "flags", "spz extensions (flag 0x2) are not supported");
  }
  if (header.flags & ~(kFlagAntialiased | kFlagHasExtensions)) {
    throw FormatError(file, "flags", "unknown header flags " + std::to_string(header.flags));
  }
  // kFlagAntialiased (mip-splatting training) only affects rendering
  // filters, not the parameters; it is accepted and not recorded.
  return header;
}

void CheckPointCount(const Header& header, std::size_t file_bytes, std::uint64_t max_ratio,
                     std::uint64_t payload_bytes, const std::string& file) {
  if (payload_bytes > kMaxPayloadBytes) {
    throw FormatError(file, "numPoints",
                      std::to_string(header.num_points) + " points need " + std::to_string(payload_bytes) +
                          " decompressed bytes, more than the " + std::to_string(kMaxPayloadBytes) +
                          "-byte cap");
  }
  if (payload_bytes > static_cast<std::uint64_t>(file_bytes) * max_ratio) {
    throw FormatError(file, "numPoints",
                      std::to_string(header.num_points) + " points need " +
                          std::to_string(payload_bytes) + " bytes, more than a " +
                          std::to_string(file_bytes) +
                          "-byte file can hold: corrupt header or truncated file");
  }
}

// Inflates into out exactly, or throws: a stream that ends early, runs past
// out, is corrupt or is followed by trailing bytes.
class GzipReader {
 public:
  GzipReader(std::string_view bytes, const std::string& file) : file_(file) {
    if (bytes.size() > std::numeric_limits<uInt>::max()) {
      throw FormatError(file, "gzip", "file larger than 4 GiB");
    }
    stream_.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(bytes.data()));
    stream_.avail_in = static_cast<uInt>(bytes.size());
    if (inflateInit2(&stream_, 16 + MAX_WBITS) != Z_OK)
      throw FormatError(file, "gzip", "inflateInit2 failed");
  }
  ~GzipReader() { inflateEnd(&stream_); }
  GzipReader(const GzipReader&) = delete;
  GzipReader& operator=(const GzipReader&) = delete;

  // Fills out completely; what_for names the data in errors. zlib counts
  // output in 32-bit uInt, so large arrays are inflated a slice at a time.
  void Read(unsigned char* out, std::size_t size, const std::string& what_for) {
    constexpr std::size_t kSlice = std::size_t{1} << 30;
    for (std::size_t done = 0; done < size;) {
      const std::size_t slice = std::min(kSlice, size - done);
      stream_.next_out = out + done;
      stream_.avail_out = static_cast<uInt>(slice);
      while (stream_.avail_out > 0) {
        if (ended_) {
          Fail(what_for, "gzip stream ends after " +
                             std::to_string(done + slice - stream_.avail_out) + " of " +
                             std::to_string(size) + " bytes: file truncated or header wrong");
        }
        Step(what_for);
      }
      done += slice;
    }
  }

  // The stream must end exactly here, with nothing after it.
  void ExpectEnd() {
    unsigned char extra;
    while (!ended_) {
      stream_.next_out = &extra;
      stream_.avail_out = 1;
      Step("end of stream");
      if (stream_.avail_out == 0) {
        Fail("end of stream", "decompressed data is longer than the header's point count implies");
      }
    }
    if (stream_.avail_in != 0) {
      Fail("end of stream", std::to_string(stream_.avail_in) + " bytes follow the gzip stream");
    }
  }

 private:
  void Step(const std::string& what_for) {
    const int result = inflate(&stream_, Z_NO_FLUSH);
    if (result == Z_STREAM_END) {
      ended_ = true;
    } else if (result == Z_BUF_ERROR && stream_.avail_in == 0) {
      Fail(what_for, "gzip data ends early: file truncated");
    } else if (result != Z_OK) {
      Fail(what_for,
           std::string("gzip data corrupt: ") + (stream_.msg ? stream_.msg : zError(result)));
    }
  }

  [[noreturn]] void Fail(const std::string& what_for, const std::string& message) const {
    throw FormatError(file_, "gzip (" + what_for + ")", message);
  }

  const std::string& file_;
  z_stream stream_ = {};
  bool ended_ = false;
};

std::vector<unsigned char> ReadLegacy(std::string_view bytes, const std::string& file,
                                      Header* header_out) {
  GzipReader gzip(bytes, file);
  unsigned char raw_header[kLegacyHeaderBytes];
  gzip.Read(raw_header, sizeof(raw_header), "header");
  const Header header = ParseCommonHeader(raw_header, file);
  if (header.version < 2 || header.version > 3) {
    throw FormatError(
        file, "version",
        std::to_string(header.version) + " in a gzip .spz; supported: 2 and 3 (and 4 unzipped)");
  }
  const std::uint64_t payload = SizesFor(header).Total();
  CheckPointCount(header, bytes.size(), kMaxDeflateRatio, payload, file);
  std::vector<unsigned char> arrays(payload);
  gzip.Read(arrays.data(), arrays.size(), "attribute arrays");
  gzip.ExpectEnd();
  *header_out = header;
  return arrays;
}

std::uint64_t LoadLe64(const unsigned char* p) {
  return std::uint64_t{LoadLe32(p)} | std::uint64_t{LoadLe32(p + 4)} << 32;
}

// One attribute array's zstd stream, located and checked against the header.
struct Stream {
  const char* name;
  std::size_t size;  // uncompressed bytes
  std::string_view compressed;
};

// Reads and checks the whole table of contents before anything is
// allocated: one stream per non-empty array, sizes matching the header, the
// streams tiling the rest of the file exactly.
std::vector<Stream> LocateStreams(std::string_view bytes, const Header& header,
                                  std::uint8_t num_streams, std::uint32_t toc_offset,
                                  const std::string& file) {
  const ArraySizes sizes = SizesFor(header);
  const std::pair<const char*, std::size_t> arrays[] = {
      {"positions", sizes.positions}, {"alphas", sizes.alphas},       {"colors", sizes.colors},
      {"scales", sizes.scales},       {"rotations", sizes.rotations}, {"sh", sizes.sh}};
  std::vector<Stream> streams;
  for (const auto& [name, size] : arrays) {
    if (size > 0) streams.push_back({name, size, {}});  // the writer skips empty arrays
  }
  if (num_streams != streams.size()) {
    throw FormatError(file, "numStreams",
                      std::to_string(num_streams) + " but " + std::to_string(streams.size()) +
                          " non-empty attribute arrays are expected for this header");
  }
  const std::uint64_t toc_end = std::uint64_t{toc_offset} + kTocEntryBytes * num_streams;
  if (toc_offset < kNgspHeaderBytes || toc_end > bytes.size()) {
    throw FormatError(file, "tocByteOffset",
                      std::to_string(toc_offset) + ": table of contents outside the file (" +
                          std::to_string(bytes.size()) + " bytes)");
  }
  std::size_t offset = static_cast<std::size_t>(toc_end);
  for (std::size_t s = 0; s < streams.size(); ++s) {
    const auto* entry =
        reinterpret_cast<const unsigned char*>(bytes.data()) + toc_offset + kTocEntryBytes * s;
    const std::uint64_t compressed = LoadLe64(entry);
    const std::uint64_t uncompressed = LoadLe64(entry + 8);
    const std::string field = std::string("stream ") + streams[s].name;
    if (uncompressed != streams[s].size) {
      throw FormatError(file, field,
                        "table of contents says " + std::to_string(uncompressed) + " bytes, " +
                            std::to_string(header.num_points) + " points need " +
                            std::to_string(streams[s].size));
    }
    if (compressed > bytes.size() - offset) {
      throw FormatError(
          file, field,
          std::to_string(compressed) + " compressed bytes run past the end of the file");
    }
    streams[s].compressed = bytes.substr(offset, static_cast<std::size_t>(compressed));
    const unsigned long long content =
        ZSTD_getFrameContentSize(streams[s].compressed.data(), streams[s].compressed.size());
    if (content == ZSTD_CONTENTSIZE_ERROR) throw FormatError(file, field, "not a zstd frame");
    if (content != ZSTD_CONTENTSIZE_UNKNOWN && content != streams[s].size) {
      throw FormatError(file, field,
                        "zstd frame holds " + std::to_string(content) + " bytes, expected " +
                            std::to_string(streams[s].size));
    }
    offset += streams[s].compressed.size();
  }
  if (offset != bytes.size()) {
    throw FormatError(file, "streams",
                      std::to_string(bytes.size() - offset) + " bytes follow the last stream");
  }
  return streams;
}

// Decompresses the streams into one buffer laid out like the legacy payload
// (the arrays back to back, in the same order); each stream is capped at its
// expected size by the output capacity.
std::vector<unsigned char> Decompress(const std::vector<Stream>& streams, std::size_t total,
                                      const std::string& file) {
  std::vector<unsigned char> out(total);
  std::size_t offset = 0;
  for (const Stream& stream : streams) {
    const std::size_t result = ZSTD_decompress(out.data() + offset, stream.size,
                                               stream.compressed.data(), stream.compressed.size());
    const std::string field = std::string("stream ") + stream.name;
    if (ZSTD_isError(result))
      throw FormatError(file, field, std::string("zstd: ") + ZSTD_getErrorName(result));
    if (result != stream.size) {
      throw FormatError(file, field,
                        "zstd produced " + std::to_string(result) + " bytes, expected " +
                            std::to_string(stream.size));
    }
    offset += stream.size;
  }
  return out;
}

std::vector<unsigned char> ReadNgsp(std::string_view bytes, const std::string& file,
                                    Header* header_out) {
  if (bytes.size() < kNgspHeaderBytes) {
    throw FormatError(file, "header",
                      "file has " + std::to_string(bytes.size()) +
                          " bytes, less than the 32-byte version-4 header");
  }
  const auto* raw = reinterpret_cast<const unsigned char*>(bytes.data());
  const Header header = ParseCommonHeader(raw, file);
  if (header.version != 4) {
    throw FormatError(
        file, "version",
        std::to_string(header.version) +
            " with an uncompressed header; only version 4 is stored so (2 and 3 are gzip files)");
  }
  CheckPointCount(header, bytes.size(), kMaxZstdRatio, SizesFor(header).Total(), file);
  *header_out = header;
  return Decompress(LocateStreams(bytes, header, raw[15], LoadLe32(raw + 16), file),
                    SizesFor(header).Total(), file);
}

// Smallest-three quaternion (v3+): the top 2 bits index the largest of
// (x, y, z, w); the other three follow in that order as sign + 9-bit magnitude
// in [0, 1/sqrt(2)], the last one in the lowest bits. Output x y z w.
void UnpackSmallestThree(const unsigned char* r, float* xyzw) {
  constexpr float kSqrt1_2 = 0.707106781186547524401f;
  constexpr std::uint32_t kMask = (1u << 9) - 1;
  std::uint32_t comp = LoadLe32(r);
  const std::uint32_t largest = comp >> 30;
  float sum_squares = 0;
  for (int i = 3; i >= 0; --i) {
    if (static_cast<std::uint32_t>(i) == largest) continue;
    const std::uint32_t mag = comp & kMask;
    const bool negative = (comp >> 9) & 1;
    comp >>= 10;
    xyzw[i] = kSqrt1_2 * static_cast<float>(mag) / static_cast<float>(kMask);
    if (negative) xyzw[i] = -xyzw[i];
    sum_squares += xyzw[i] * xyzw[i];
  }
  // Three components of up to 1/sqrt(2) each can sum above 1 in corrupt
  // data; clamp so that such a file decodes to finite values.
  xyzw[largest] = std::sqrt(std::max(0.0f, 1.0f - sum_squares));
}

// Version 2: x y z as u8 in [-1, 1]; w >= 0 recovered from the unit norm.
void UnpackFirstThree(const unsigned char* r, float* xyzw) {
  float squared = 0;
  for (int i = 0; i < 3; ++i) {
    xyzw[i] = static_cast<float>(r[i]) / 127.5f - 1.0f;
    squared += xyzw[i] * xyzw[i];
  }
  xyzw[3] = std::sqrt(std::max(0.0f, 1.0f - squared));
}

GaussianCloud Decode(const Header& header, const std::vector<unsigned char>& arrays) {
  const ArraySizes sizes = SizesFor(header);
  const unsigned char* positions = arrays.data();
  const unsigned char* alphas = positions + sizes.positions;
  const unsigned char* colors = alphas + sizes.alphas;
  const unsigned char* scales = colors + sizes.colors;
  const unsigned char* rotations = scales + sizes.scales;
  const unsigned char* sh = rotations + sizes.rotations;
  const std::size_t rotation_bytes = header.version >= 3 ? 4 : 3;

  GaussianCloud cloud;
  cloud.sh_degree = header.sh_degree;
  cloud.resize(header.num_points);
  const std::size_t k = static_cast<std::size_t>(cloud.num_sh_coefficients());
  const float position_scale = 1.0f / static_cast<float>(1 << header.fractional_bits);
  for (std::size_t i = 0; i < header.num_points; ++i) {
    for (int d = 0; d < 3; ++d) {
      const unsigned char* p = positions + 9 * i + 3 * d;
      std::int32_t fixed = p[0] | p[1] << 8 | p[2] << 16;
      if (fixed & 0x800000) fixed -= 1 << 24;  // sign-extend 24 bits
      cloud.means[3 * i + d] = kFlipPosition[d] * static_cast<float>(fixed) * position_scale;
      cloud.log_scales[3 * i + d] = static_cast<float>(scales[3 * i + d]) / 16.0f - 10.0f;
      cloud.sh[i * k * 3 + d] =
          (static_cast<float>(colors[3 * i + d]) / 255.0f - 0.5f) / kColorScale;
    }
    float xyzw[4];
    if (rotation_bytes == 4) {
      UnpackSmallestThree(rotations + 4 * i, xyzw);
    } else {
      UnpackFirstThree(rotations + 3 * i, xyzw);
    }
    cloud.rotations[4 * i + 0] = xyzw[3];
    for (int d = 0; d < 3; ++d) cloud.rotations[4 * i + 1 + d] = kFlipQuaternionXyz[d] * xyzw[d];
    // As the reference loader: alpha 0 and 255 would give infinite logits.
    const float alpha =
        std::clamp(static_cast<float>(alphas[i]) / 255.0f, 1.0f / 255.0f, 254.0f / 255.0f);
    cloud.opacity_logits[i] = std::log(alpha / (1.0f - alpha));
    for (std::size_t coefficient = 1; coefficient < k; ++coefficient) {
      for (std::size_t c = 0; c < 3; ++c) {
        const unsigned char v = sh[(i * (k - 1) + coefficient - 1) * 3 + c];
        cloud.sh[(i * k + coefficient) * 3 + c] =
            kFlipSh[coefficient - 1] * (static_cast<float>(v) - 128.0f) / 128.0f;
      }
    }
  }
  return cloud;
}

}  // namespace

GaussianCloud ReadSpz(const std::string& path) {
  const ply::FileBytes file_bytes = ply::ReadFileBytes(path);
  const std::string_view bytes = file_bytes;
  Header header;
  std::vector<unsigned char> arrays;
  if (bytes.size() >= 2 && static_cast<unsigned char>(bytes[0]) == 0x1f &&
      static_cast<unsigned char>(bytes[1]) == 0x8b) {
    arrays = ReadLegacy(bytes, path, &header);
  } else if (bytes.size() >= 4 &&
             LoadLe32(reinterpret_cast<const unsigned char*>(bytes.data())) == kMagic) {
    arrays = ReadNgsp(bytes, path, &header);
  } else {
    throw FormatError(path, "magic", "neither gzip (1f 8b) nor \"NGSP\": not an .spz file");
  }
  return Decode(header, arrays);
}

}  // namespace ugs
