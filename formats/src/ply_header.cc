#include "ply_header.h"

#include <algorithm>
#include <array>
#include <bit>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <limits>
#include <memory>
#include <new>
#include <system_error>
#include <type_traits>

#if defined(__linux__)
#include <sys/mman.h>
#endif

#include "ugs/formats/error.h"

namespace ugs::ply {
namespace {

// A header longer than this is not a splat file (an INRIA SH-3 header is
// about 1.5 KB); the cap keeps a missing end_header from scanning gigabytes.
constexpr std::size_t kMaxHeaderBytes = 1 << 20;

struct FileCloser {
  void operator()(std::FILE* f) const { std::fclose(f); }
};
using UniqueFile = std::unique_ptr<std::FILE, FileCloser>;

UniqueFile OpenForReading(const std::string& path) {
  UniqueFile file(std::fopen(path.c_str(), "rb"));
  if (!file) throw FormatError(path, "file", std::string("cannot open: ") + std::strerror(errno));
  // Directories and devices open fine but have no meaningful size.
  std::error_code error;
  if (!std::filesystem::is_regular_file(path, error))
    throw FormatError(path, "file", "not a regular file");
  return file;
}

std::size_t FileSize(std::FILE* file, const std::string& path) {
  if (std::fseek(file, 0, SEEK_END) != 0) {
    throw FormatError(path, "file", std::string("cannot seek: ") + std::strerror(errno));
  }
  const long size = std::ftell(file);
  if (size < 0)
    throw FormatError(path, "file", std::string("cannot tell size: ") + std::strerror(errno));
  std::rewind(file);
  return static_cast<std::size_t>(size);
}

void ReadExactly(std::FILE* file, char* out, std::size_t size, const std::string& path) {
  if (size > 0 && std::fread(out, 1, size, file) != size) {
    throw FormatError(path, "file", "short read of " + std::to_string(size) + " bytes");
  }
}

struct TypeName {
  std::string_view name;
  ScalarType type;
};

// Both the classic PLY names and the sized aliases some writers use.
constexpr std::array<TypeName, 16> kTypeNames = {{
    {"char", ScalarType::kInt8},
    {"int8", ScalarType::kInt8},
    {"uchar", ScalarType::kUint8},
    {"uint8", ScalarType::kUint8},
    {"short", ScalarType::kInt16},
    {"int16", ScalarType::kInt16},
    {"ushort", ScalarType::kUint16},
    {"uint16", ScalarType::kUint16},
    {"int", ScalarType::kInt32},
    {"int32", ScalarType::kInt32},
    {"uint", ScalarType::kUint32},
    {"uint32", ScalarType::kUint32},
    {"float", ScalarType::kFloat32},
    {"float32", ScalarType::kFloat32},
    {"double", ScalarType::kFloat64},
    {"float64", ScalarType::kFloat64},
}};

bool ParseTypeName(std::string_view name, ScalarType* type) {
  for (const TypeName& entry : kTypeNames) {
    if (entry.name == name) {
      *type = entry.type;
      return true;
    }
  }
  return false;
}

std::vector<std::string_view> SplitWords(std::string_view line) {
  std::vector<std::string_view> words;
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
    const std::size_t start = i;
    while (i < line.size() && line[i] != ' ' && line[i] != '\t') ++i;
    if (i > start) words.push_back(line.substr(start, i - start));
  }
  return words;
}

// Incrementally builds a Header from its lines, keeping track of the line
// number so every error says where the header went wrong.
class HeaderParser {
 public:
  explicit HeaderParser(const std::string& file) : file_(file) {}

  Header Parse(std::string_view bytes) {
    if (!HasPlyMagic(bytes)) {
      throw FormatError(file_, "magic", "file does not start with the line \"ply\"");
    }
    std::size_t pos = 0;
    while (true) {
      const std::size_t newline = bytes.find('\n', pos);
      if (newline == std::string_view::npos || newline > kMaxHeaderBytes) {
        throw FormatError(file_, "header",
                          "no \"end_header\" line within the first " +
                              std::to_string(std::min(bytes.size(), kMaxHeaderBytes)) +
                              " bytes (truncated or not a PLY file)");
      }
      std::string_view line = bytes.substr(pos, newline - pos);
      if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
      pos = newline + 1;
      ++line_number_;
      if (ParseLine(line)) break;
    }
    if (!seen_format_) throw FormatError(file_, "header", "no \"format\" line");
    header_.data_offset = pos;
    return std::move(header_);
  }

 private:
  // Returns true at end_header.
  bool ParseLine(std::string_view line) {
    const std::vector<std::string_view> words = SplitWords(line);
    if (words.empty()) return false;
    const std::string_view keyword = words[0];
    if (line_number_ == 1) {
      if (keyword != "ply" || words.size() != 1) Fail("first line must be \"ply\"");
      return false;
    }
    if (keyword == "comment" || keyword == "obj_info") {
      header_.comments.emplace_back(line.substr(std::min(line.size(), keyword.size() + 1)));
    } else if (keyword == "format") {
      ParseFormat(words);
    } else if (keyword == "element") {
      ParseElement(words);
    } else if (keyword == "property") {
      ParseProperty(words);
    } else if (keyword == "end_header") {
      return true;
    } else {
      Fail("unknown header keyword \"" + std::string(keyword) + "\"");
    }
    return false;
  }

  void ParseFormat(const std::vector<std::string_view>& words) {
    if (seen_format_) Fail("second \"format\" line");
    if (words.size() != 3)
      Fail("expected \"format <ascii|binary_little_endian|binary_big_endian> 1.0\"");
    if (words[1] == "ascii") {
      header_.format = Format::kAscii;
    } else if (words[1] == "binary_little_endian") {
      header_.format = Format::kBinaryLittleEndian;
    } else if (words[1] == "binary_big_endian") {
      header_.format = Format::kBinaryBigEndian;
    } else {
      Fail("unknown format \"" + std::string(words[1]) + "\"");
    }
    if (words[2] != "1.0")
      Fail("unsupported PLY version \"" + std::string(words[2]) + "\" (expected 1.0)");
    seen_format_ = true;
  }

  void ParseElement(const std::vector<std::string_view>& words) {
    if (!seen_format_) Fail("\"element\" before the \"format\" line");
    if (words.size() != 3) Fail("expected \"element <name> <count>\"");
    if (header_.Find(words[1]) != nullptr)
      Fail("duplicate element \"" + std::string(words[1]) + "\"");
    Element element;
    element.name = std::string(words[1]);
    const std::string_view count = words[2];
    const auto [end, ec] =
        std::from_chars(count.data(), count.data() + count.size(), element.count);
    if (ec != std::errc() || end != count.data() + count.size()) {
      Fail("element \"" + element.name + "\" count \"" + std::string(count) +
           "\" is not a non-negative integer");
    }
    if (element.count > kMaxElementCount) {
      Fail("element \"" + element.name + "\" count " + std::string(count) +
           " is absurd (more than 2^31 records)");
    }
    header_.elements.push_back(std::move(element));
  }

  void ParseProperty(const std::vector<std::string_view>& words) {
    if (header_.elements.empty()) Fail("\"property\" before any \"element\"");
    Element& element = header_.elements.back();
    Property property;
    if (words.size() >= 2 && words[1] == "list") {
      // Kept so that a reader can name it; Body rejects elements with lists.
      if (words.size() != 5) Fail("expected \"property list <count type> <item type> <name>\"");
      ScalarType ignored;
      if (!ParseTypeName(words[2], &ignored) || !ParseTypeName(words[3], &property.type)) {
        Fail("unknown type in list property \"" + std::string(words[4]) + "\"");
      }
      property.is_list = true;
      property.name = std::string(words[4]);
    } else {
      if (words.size() != 3) Fail("expected \"property <type> <name>\"");
      if (!ParseTypeName(words[1], &property.type)) {
        Fail("unknown property type \"" + std::string(words[1]) + "\" for \"" +
             std::string(words[2]) + "\"");
      }
      property.name = std::string(words[2]);
      property.offset = element.stride;
      element.stride += ScalarSize(property.type);
    }
    if (element.Find(property.name) != nullptr) {
      Fail("duplicate property \"" + property.name + "\" in element \"" + element.name + "\"");
    }
    element.properties.push_back(std::move(property));
  }

  [[noreturn]] void Fail(const std::string& message) const {
    throw FormatError(file_, "header line " + std::to_string(line_number_), message);
  }

  const std::string& file_;
  Header header_;
  int line_number_ = 0;
  bool seen_format_ = false;
};

// Parses one ASCII token as the property's type into out (native byte order).
// Integers must fit the declared type; a "1.5" for an int is an error.
template <typename T>
bool ParseAsciiAs(std::string_view token, char* out) {
  T value{};
  if constexpr (std::is_floating_point_v<T>) {
    double parsed = 0;
    const auto [end, ec] = std::from_chars(token.data(), token.data() + token.size(), parsed);
    // from_chars reports overflow as out of range; keep it as inf so that the
    // reader's finiteness check names the field rather than failing here.
    if (ec == std::errc::result_out_of_range) {
      parsed = token.front() == '-' ? -std::numeric_limits<double>::infinity()
                                    : std::numeric_limits<double>::infinity();
    } else if (ec != std::errc() || end != token.data() + token.size()) {
      return false;
    }
    // Converting a double beyond the float range is undefined: saturate to
    // inf, which the reader then reports as not finite.
    if (std::fabs(parsed) > std::numeric_limits<T>::max()) {
      parsed = std::copysign(std::numeric_limits<double>::infinity(), parsed);
    }
    value = static_cast<T>(parsed);
  } else {
    const auto [end, ec] = std::from_chars(token.data(), token.data() + token.size(), value);
    if (ec != std::errc() || end != token.data() + token.size()) return false;
  }
  std::memcpy(out, &value, sizeof(T));
  return true;
}

bool ParseAscii(std::string_view token, ScalarType type, char* out) {
  switch (type) {
    case ScalarType::kInt8:
      return ParseAsciiAs<std::int8_t>(token, out);
    case ScalarType::kUint8:
      return ParseAsciiAs<std::uint8_t>(token, out);
    case ScalarType::kInt16:
      return ParseAsciiAs<std::int16_t>(token, out);
    case ScalarType::kUint16:
      return ParseAsciiAs<std::uint16_t>(token, out);
    case ScalarType::kInt32:
      return ParseAsciiAs<std::int32_t>(token, out);
    case ScalarType::kUint32:
      return ParseAsciiAs<std::uint32_t>(token, out);
    case ScalarType::kFloat32:
      return ParseAsciiAs<float>(token, out);
    case ScalarType::kFloat64:
      return ParseAsciiAs<double>(token, out);
  }
  return false;
}

bool IsSpace(char c) { return c == ' ' || c == '\t' || c == '\n' || c == '\r'; }

void RejectLists(const Header& header, const std::string& file) {
  for (const Element& element : header.elements) {
    for (const Property& property : element.properties) {
      if (property.is_list) {
        throw FormatError(
            file, FieldName(element, property),
            "list properties are not supported (splat files have fixed-size records)");
      }
    }
  }
}

}  // namespace

void AdviseHugePages(void* data, std::size_t bytes) {
#if defined(__linux__) && defined(MADV_HUGEPAGE)
  constexpr std::uintptr_t kHugePage = std::uintptr_t{2} << 20;
  const std::uintptr_t begin =
      (reinterpret_cast<std::uintptr_t>(data) + kHugePage - 1) & ~(kHugePage - 1);
  const std::uintptr_t end = (reinterpret_cast<std::uintptr_t>(data) + bytes) & ~(kHugePage - 1);
  // Advice only: where the kernel declines, the memory simply stays in 4 KiB pages.
  if (end > begin) madvise(reinterpret_cast<void*>(begin), end - begin, MADV_HUGEPAGE);
#else
  (void)data;
  (void)bytes;
#endif
}

FileBytes::FileBytes(std::size_t size)
    : data_(static_cast<char*>(std::malloc(std::max<std::size_t>(size, 1)))), size_(size) {
  if (!data_) throw std::bad_alloc();
  AdviseHugePages(data_.get(), size);
}

void FileBytes::Free::operator()(char* p) const { std::free(p); }

FileBytes ReadFileBytes(const std::string& path) {
  UniqueFile file = OpenForReading(path);
  FileBytes bytes(FileSize(file.get(), path));
  ReadExactly(file.get(), bytes.data(), bytes.size(), path);
  return bytes;
}

std::string ReadFilePrefix(const std::string& path, std::size_t max_bytes) {
  UniqueFile file = OpenForReading(path);
  std::string bytes(std::min(FileSize(file.get(), path), max_bytes), '\0');
  ReadExactly(file.get(), bytes.data(), bytes.size(), path);
  return bytes;
}

std::size_t ScalarSize(ScalarType type) {
  switch (type) {
    case ScalarType::kInt8:
    case ScalarType::kUint8:
      return 1;
    case ScalarType::kInt16:
    case ScalarType::kUint16:
      return 2;
    case ScalarType::kInt32:
    case ScalarType::kUint32:
    case ScalarType::kFloat32:
      return 4;
    case ScalarType::kFloat64:
      return 8;
  }
  return 0;
}

const char* ScalarTypeName(ScalarType type) {
  switch (type) {
    case ScalarType::kInt8:
      return "char";
    case ScalarType::kUint8:
      return "uchar";
    case ScalarType::kInt16:
      return "short";
    case ScalarType::kUint16:
      return "ushort";
    case ScalarType::kInt32:
      return "int";
    case ScalarType::kUint32:
      return "uint";
    case ScalarType::kFloat32:
      return "float";
    case ScalarType::kFloat64:
      return "double";
  }
  return "?";
}

const Property* Element::Find(std::string_view property_name) const {
  for (const Property& property : properties) {
    if (property.name == property_name) return &property;
  }
  return nullptr;
}

const Element* Header::Find(std::string_view element_name) const {
  for (const Element& element : elements) {
    if (element.name == element_name) return &element;
  }
  return nullptr;
}

std::string ByteOrderHint(Format format) {
  switch (format) {
    case Format::kAscii:
      return "";
    case Format::kBinaryLittleEndian:
      return " (if the data's byte order differs from the header's binary_little_endian, values "
             "read like this)";
    case Format::kBinaryBigEndian:
      return " (if the data's byte order differs from the header's binary_big_endian, values read "
             "like this)";
  }
  return "";
}

bool HasPlyMagic(std::string_view bytes) {
  return bytes.starts_with("ply\n") || bytes.starts_with("ply\r\n");
}

Header ParseHeader(std::string_view bytes, const std::string& file) {
  return HeaderParser(file).Parse(bytes);
}

std::string FieldName(const Element& element, const Property& property) {
  return "element " + element.name + " property " + property.name;
}

Body::Body(const Header& header, std::string_view bytes, const std::string& file) {
  RejectLists(header, file);
  if (header.format == Format::kAscii) {
    ConvertAscii(header, bytes, file);
  } else {
    LocateBinary(header, bytes, file);
  }
}

const ElementData* Body::Find(std::string_view element_name) const {
  for (const ElementData& data : elements_) {
    if (data.element->name == element_name) return &data;
  }
  return nullptr;
}

void Body::LocateBinary(const Header& header, std::string_view bytes, const std::string& file) {
  const bool file_big_endian = header.format == Format::kBinaryBigEndian;
  const bool swap = file_big_endian != (std::endian::native == std::endian::big);
  std::size_t offset = header.data_offset;
  for (const Element& element : header.elements) {
    const std::size_t remaining = bytes.size() - offset;
    // count <= 2^31 and stride is a few hundred bytes: the product fits 64 bits.
    const std::uint64_t needed = element.count * element.stride;
    if (needed > remaining) {
      throw FormatError(file, "element " + element.name,
                        "header declares " + std::to_string(element.count) + " records of " +
                            std::to_string(element.stride) + " bytes (" + std::to_string(needed) +
                            " bytes) but only " + std::to_string(remaining) +
                            " bytes remain: file truncated or count wrong");
    }
    elements_.push_back(
        {&element, bytes.data() + offset, static_cast<std::size_t>(element.count), swap});
    offset += needed;
  }
  if (offset != bytes.size()) {
    throw FormatError(file, "body",
                      std::to_string(bytes.size() - offset) +
                          " bytes follow the last element: the header's element counts do not "
                          "match the file size");
  }
}

void Body::ConvertAscii(const Header& header, std::string_view bytes, const std::string& file) {
  std::size_t pos = header.data_offset;
  auto next_token = [&]() -> std::string_view {
    while (pos < bytes.size() && IsSpace(bytes[pos])) ++pos;
    const std::size_t start = pos;
    while (pos < bytes.size() && !IsSpace(bytes[pos])) ++pos;
    return bytes.substr(start, pos - start);
  };
  ascii_records_.reserve(header.elements.size());
  for (const Element& element : header.elements) {
    // Each value takes at least two characters (digit and separator); this
    // bounds the allocation below by the file size.
    const std::uint64_t values = element.count * element.properties.size();
    if (values > (bytes.size() - pos) / 2 + 1) {
      throw FormatError(file, "element " + element.name,
                        "header declares " + std::to_string(element.count) +
                            " records but the file is too short to hold them");
    }
    std::vector<char>& records = ascii_records_.emplace_back(element.count * element.stride);
    for (std::size_t i = 0; i < element.count; ++i) {
      char* record = records.data() + i * element.stride;
      for (const Property& property : element.properties) {
        const std::string_view token = next_token();
        if (token.empty()) {
          throw FormatError(
              file, FieldName(element, property),
              "file ends at record " + std::to_string(i) + " of " + std::to_string(element.count));
        }
        if (!ParseAscii(token, property.type, record + property.offset)) {
          throw FormatError(file, FieldName(element, property),
                            "\"" + std::string(token) + "\" at record " + std::to_string(i) +
                                " is not a valid " + ScalarTypeName(property.type));
        }
      }
    }
    elements_.push_back({&element, records.data(), static_cast<std::size_t>(element.count), false});
  }
  if (!next_token().empty()) {
    throw FormatError(file, "body",
                      "values follow the last element: the header's element counts do not match "
                      "the file");
  }
}

}  // namespace ugs::ply
