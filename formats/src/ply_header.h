// Shared PLY plumbing for the splat readers: whole-file loading, the header
// parser, and an element locator that turns every element (binary or ASCII)
// into fixed-stride records whose scalars any reader converts with ReadScalar.
// Internal to ugs_formats_splats; not a public header.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstring>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

namespace ugs::ply {

// Asks the kernel to back the 2 MiB-aligned part of [data, data + bytes) with
// transparent huge pages (Linux; a no-op elsewhere). Call it on fresh,
// untouched memory: on virtual machines the page faults of filling a 40 MB
// buffer cost about 100 ms with 4 KiB pages and 6 ms with huge pages, more
// than parsing the splat file itself.
void AdviseHugePages(void* data, std::size_t bytes);

// A whole file's bytes in one allocation (not zero-filled first).
class FileBytes {
 public:
  explicit FileBytes(std::size_t size);

  char* data() { return data_.get(); }
  const char* data() const { return data_.get(); }
  std::size_t size() const { return size_; }
  operator std::string_view() const { return {data_.get(), size_}; }

 private:
  struct Free {
    void operator()(char* p) const;
  };
  std::unique_ptr<char, Free> data_;
  std::size_t size_ = 0;
};

// The whole file, read with one call. Throws FormatError if it cannot be read.
FileBytes ReadFileBytes(const std::string& path);
// At most max_bytes from the start of the file (for format sniffing).
std::string ReadFilePrefix(const std::string& path, std::size_t max_bytes);

enum class Format { kAscii, kBinaryLittleEndian, kBinaryBigEndian };

enum class ScalarType { kInt8, kUint8, kInt16, kUint16, kInt32, kUint32, kFloat32, kFloat64 };

std::size_t ScalarSize(ScalarType type);
// The PLY spelling used in headers and messages ("float", "uchar", ...).
const char* ScalarTypeName(ScalarType type);

struct Property {
  std::string name;
  ScalarType type = ScalarType::kFloat32;
  bool is_list = false;    // "property list ..."; records then have no fixed size.
  std::size_t offset = 0;  // byte offset inside a record (meaningless for lists)
};

struct Element {
  std::string name;
  std::uint64_t count = 0;
  std::vector<Property> properties;
  std::size_t stride = 0;  // bytes per record (sum of scalar sizes)

  const Property* Find(std::string_view property_name) const;
};

struct Header {
  Format format = Format::kBinaryLittleEndian;
  std::vector<Element> elements;
  std::vector<std::string> comments;
  std::size_t data_offset = 0;  // first byte after "end_header\n"

  const Element* Find(std::string_view element_name) const;
};

// Largest element count any reader accepts: splat files hold at most tens of
// millions of records, and counts >= 2^31 are corrupt headers or hostile input.
inline constexpr std::uint64_t kMaxElementCount = std::uint64_t{1} << 31;

// No splat parameter comes near this magnitude (exp(1e10) is already
// infinite); byte-swapped floats (a header claiming the wrong byte order)
// mostly land beyond it or on NaN, so readers reject values outside it.
inline constexpr double kMaxPlausibleMagnitude = 1e10;

// For errors about such values in binary files: " (if the data's byte order
// differs from the header's <format>, values read like this)"; "" for ASCII.
std::string ByteOrderHint(Format format);

// True when bytes start with a PLY magic line ("ply\n" or "ply\r\n").
bool HasPlyMagic(std::string_view bytes);

// Parses the header at the start of bytes. Throws FormatError(file, ...) naming
// the offending line for anything malformed; counts above kMaxElementCount are
// rejected here, before any reader sizes an allocation by them.
Header ParseHeader(std::string_view bytes, const std::string& file);

// One element's records: count * stride bytes. swap_bytes is set when the
// scalars are stored in the other byte order than this machine's.
struct ElementData {
  const Element* element = nullptr;
  const char* records = nullptr;
  std::size_t count = 0;
  bool swap_bytes = false;
};

// Locates every element's records in bytes (which must outlive the body). For
// binary files this checks count * stride against the bytes left before
// touching them and requires the records to end exactly at the end of the
// file; ASCII records are converted once into native-order binary records.
class Body {
 public:
  Body(const Header& header, std::string_view bytes, const std::string& file);

  // nullptr when the header has no such element.
  const ElementData* Find(std::string_view element_name) const;

 private:
  void LocateBinary(const Header& header, std::string_view bytes, const std::string& file);
  void ConvertAscii(const Header& header, std::string_view bytes, const std::string& file);

  std::vector<ElementData> elements_;
  std::vector<std::vector<char>> ascii_records_;  // one buffer per element
};

template <typename T>
T LoadRaw(const char* p, bool swap_bytes) {
  T value;
  if (swap_bytes) {
    char reversed[sizeof(T)];
    for (std::size_t i = 0; i < sizeof(T); ++i) reversed[i] = p[sizeof(T) - 1 - i];
    std::memcpy(&value, reversed, sizeof(T));
  } else {
    std::memcpy(&value, p, sizeof(T));
  }
  return value;
}

// Reads one stored scalar of the given type and converts it to Out (float,
// double or uint32_t: the callers check that the stored type suits the field).
template <typename Out>
Out ReadScalar(const char* p, ScalarType type, bool swap_bytes) {
  switch (type) {
    case ScalarType::kInt8:
      return static_cast<Out>(LoadRaw<std::int8_t>(p, swap_bytes));
    case ScalarType::kUint8:
      return static_cast<Out>(LoadRaw<std::uint8_t>(p, swap_bytes));
    case ScalarType::kInt16:
      return static_cast<Out>(LoadRaw<std::int16_t>(p, swap_bytes));
    case ScalarType::kUint16:
      return static_cast<Out>(LoadRaw<std::uint16_t>(p, swap_bytes));
    case ScalarType::kInt32:
      return static_cast<Out>(LoadRaw<std::int32_t>(p, swap_bytes));
    case ScalarType::kUint32:
      return static_cast<Out>(LoadRaw<std::uint32_t>(p, swap_bytes));
    case ScalarType::kFloat32:
      return static_cast<Out>(LoadRaw<float>(p, swap_bytes));
    case ScalarType::kFloat64:
      return static_cast<Out>(LoadRaw<double>(p, swap_bytes));
  }
  return Out{};
}

// Convenience for record-wise access: property p of record i.
template <typename Out>
Out ReadProperty(const ElementData& data, std::size_t i, const Property& p) {
  return ReadScalar<Out>(data.records + i * data.element->stride + p.offset, p.type,
                         data.swap_bytes);
}

// "element vertex property x" style field names for FormatError.
std::string FieldName(const Element& element, const Property& property);

}  // namespace ugs::ply
