#include "ugs/formats/splat_io.h"

#include <algorithm>
#include <cstdio>
#include <string_view>

#include "ply_header.h"
#include "ugs/formats/error.h"

namespace ugs {
namespace {

// Enough for any splat PLY header; ParseHeader reports a longer one as
// missing its end_header line.
constexpr std::size_t kSniffBytes = 1 << 20;

bool IsCompressedLayout(const ply::Header& header) {
  const ply::Element* vertex = header.Find("vertex");
  return header.Find("chunk") != nullptr && vertex != nullptr &&
         vertex->Find("packed_position") != nullptr;
}

std::string HexPrefix(std::string_view bytes) {
  std::string hex;
  char buffer[4];
  for (std::size_t i = 0; i < std::min<std::size_t>(bytes.size(), 4); ++i) {
    std::snprintf(buffer, sizeof(buffer), "%02x ", static_cast<unsigned char>(bytes[i]));
    hex += buffer;
  }
  return hex.empty() ? "(empty file)" : hex.substr(0, hex.size() - 1);
}

}  // namespace

const char* SplatFormatName(SplatFormat format) {
  switch (format) {
    case SplatFormat::kInriaPly:
      return "3dgs-ply";
    case SplatFormat::kCompressedPly:
      return "compressed-ply";
    case SplatFormat::kSpz:
      return "spz";
  }
  return "unknown";
}

SplatFormat DetectSplatFormat(const std::string& path) {
  const std::string prefix = ply::ReadFilePrefix(path, kSniffBytes);
  if (ply::HasPlyMagic(prefix)) {
    const ply::Header header = ply::ParseHeader(prefix, path);
    if (IsCompressedLayout(header)) return SplatFormat::kCompressedPly;
    if (header.Find("vertex") != nullptr) return SplatFormat::kInriaPly;
    throw FormatError(path, "element vertex", "PLY without a vertex element is not a splat file");
  }
  const bool gzip = prefix.size() >= 2 && static_cast<unsigned char>(prefix[0]) == 0x1f &&
                    static_cast<unsigned char>(prefix[1]) == 0x8b;
  // Legacy .spz files are gzip streams; version 4 starts with "NGSP".
  if (gzip || std::string_view(prefix).starts_with("NGSP")) return SplatFormat::kSpz;
  throw FormatError(path, "magic",
                    "unknown splat format: first bytes " + HexPrefix(prefix) +
                        " (expected \"ply\", gzip 1f 8b or \"NGSP\")");
}

GaussianCloud ReadSplatFile(const std::string& path, SplatFormat* format_out) {
  const SplatFormat format = DetectSplatFormat(path);
  if (format_out != nullptr) *format_out = format;
  switch (format) {
    case SplatFormat::kInriaPly:
      return ReadInriaPly(path);
    case SplatFormat::kCompressedPly:
      return ReadCompressedPly(path);
    case SplatFormat::kSpz:
      return ReadSpz(path);
  }
  throw FormatError(path, "format", "unhandled splat format");
}

}  // namespace ugs
