// The map file's integrity trailer (docs/map-format.md): the OpenVDB content
// is followed by "UGSMAPCK", its length (uint64 LE) and its CRC-32 (uint32
// LE). OpenVDB does not check the sizes it reads (a truncated file makes it
// allocate from garbage lengths and read uninitialised memory), so nothing
// reaches OpenVDB before the trailer has proven the bytes are exactly those
// written. OpenVDB tools ignore bytes after the last grid, so the file stays a
// plain .vdb for them. Internal to ugs_formats_map.
#pragma once

#include <cstddef>
#include <streambuf>
#include <string>
#include <string_view>

namespace ugs::map_internal {

inline constexpr std::size_t kVdbMagicBytes = 8;  // OpenVDB starts with OPENVDB_MAGIC as int64 LE

// The first kVdbMagicBytes of every OpenVDB file.
std::string VdbMagic();

// Appends the trailer to the OpenVDB file at file_path; errors name path.
void Seal(const std::string& path, const std::string& file_path);

// Proves that bytes (the file at path) are exactly what a writer sealed;
// throws FormatError(path, "file", ...) saying what is wrong otherwise.
void VerifySeal(const std::string& path, std::string_view bytes);

// "<what>: <strerror(errno)>".
std::string SystemError(const std::string& what);

// An input stream buffer over bytes held elsewhere: OpenVDB parses the file
// in place, without the copy an istringstream would make.
class MemoryStreamBuf : public std::streambuf {
 public:
  explicit MemoryStreamBuf(std::string_view bytes);

 protected:
  pos_type seekoff(off_type offset, std::ios_base::seekdir dir, std::ios_base::openmode which) override;
  pos_type seekpos(pos_type position, std::ios_base::openmode which) override;
};

}  // namespace ugs::map_internal
