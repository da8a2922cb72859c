#include "map_file_seal.h"

#include <openvdb/version.h>
#include <zlib.h>

#include <algorithm>
#include <cerrno>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <sstream>

#include "ply_header.h"  // whole-file reads
#include "ugs/formats/error.h"

namespace ugs::map_internal {
namespace {

constexpr char kSealMagic[8] = {'U', 'G', 'S', 'M', 'A', 'P', 'C', 'K'};
constexpr std::size_t kSealBytes = 8 + 8 + 4;

void PutLittleEndian(std::string& bytes, std::uint64_t value, int count) {
  for (int b = 0; b < count; ++b) bytes.push_back(static_cast<char>((value >> (8 * b)) & 0xff));
}

std::uint64_t GetLittleEndian(const char* bytes, int count) {
  std::uint64_t value = 0;
  for (int b = 0; b < count; ++b) {
    value |= static_cast<std::uint64_t>(static_cast<unsigned char>(bytes[b])) << (8 * b);
  }
  return value;
}

std::uint32_t Crc32(std::string_view bytes) {
  uLong crc = crc32(0L, Z_NULL, 0);
  constexpr std::size_t kBlock = std::size_t{1} << 30;  // crc32 takes a uInt length
  for (std::size_t at = 0; at < bytes.size(); at += kBlock) {
    const std::size_t take = std::min(kBlock, bytes.size() - at);
    crc = crc32(crc, reinterpret_cast<const Bytef*>(bytes.data() + at), static_cast<uInt>(take));
  }
  return static_cast<std::uint32_t>(crc);
}

}  // namespace

std::string VdbMagic() {
  std::string magic;
  PutLittleEndian(magic, openvdb::OPENVDB_MAGIC, kVdbMagicBytes);
  return magic;
}

std::string SystemError(const std::string& what) { return what + ": " + std::strerror(errno); }

MemoryStreamBuf::MemoryStreamBuf(std::string_view bytes) {
  char* begin = const_cast<char*>(bytes.data());  // the get area is only read from
  setg(begin, begin, begin + bytes.size());
}

MemoryStreamBuf::pos_type MemoryStreamBuf::seekoff(off_type offset, std::ios_base::seekdir dir,
                                                   std::ios_base::openmode which) {
  const off_type base = dir == std::ios_base::beg   ? 0
                        : dir == std::ios_base::cur ? gptr() - eback()
                                                    : egptr() - eback();
  return seekpos(pos_type(base + offset), which);
}

MemoryStreamBuf::pos_type MemoryStreamBuf::seekpos(pos_type position, std::ios_base::openmode which) {
  const off_type at = off_type(position);
  if (!(which & std::ios_base::in) || at < 0 || at > egptr() - eback()) return pos_type(off_type(-1));
  setg(eback(), eback() + at, egptr());
  return position;
}

void Seal(const std::string& path, const std::string& file_path) {
  const ply::FileBytes content = ply::ReadFileBytes(file_path);
  std::string trailer(kSealMagic, sizeof(kSealMagic));
  PutLittleEndian(trailer, content.size(), 8);
  PutLittleEndian(trailer, Crc32(content), 4);
  std::ofstream file(file_path, std::ios::binary | std::ios::app);
  if (!file.write(trailer.data(), static_cast<std::streamsize>(trailer.size())) || !file.flush()) {
    throw FormatError(path, "file", SystemError("cannot write"));
  }
}

void VerifySeal(const std::string& path, std::string_view bytes) {
  if (!bytes.starts_with(VdbMagic())) {
    throw FormatError(path, "file", "not an OpenVDB file (no OpenVDB magic number at its start).");
  }
  const std::string size_text = " (the file holds " + std::to_string(bytes.size()) + " bytes)";
  if (bytes.size() < kVdbMagicBytes + kSealBytes ||
      !bytes.substr(bytes.size() - kSealBytes).starts_with(std::string_view(kSealMagic, sizeof(kSealMagic)))) {
    throw FormatError(path, "file",
                      "truncated, or not written by WriteMapFile: no UGS integrity trailer at its "
                      "end" + size_text + ".");
  }
  const std::string_view content = bytes.substr(0, bytes.size() - kSealBytes);
  const char* trailer = bytes.data() + content.size();
  const std::uint64_t content_bytes = GetLittleEndian(trailer + 8, 8);
  if (content_bytes != content.size()) {
    throw FormatError(path, "file",
                      "the trailer records " + std::to_string(content_bytes) +
                          " bytes of content before it, but " + std::to_string(content.size()) +
                          " are there" + size_text + ".");
  }
  const auto stored_crc = static_cast<std::uint32_t>(GetLittleEndian(trailer + 16, 4));
  const std::uint32_t crc = Crc32(content);
  if (crc != stored_crc) {
    std::ostringstream out;
    out << "corrupt: the content's CRC-32 is " << std::hex << crc << ", the trailer records "
        << stored_crc << ".";
    throw FormatError(path, "file", out.str());
  }
}

}  // namespace ugs::map_internal
