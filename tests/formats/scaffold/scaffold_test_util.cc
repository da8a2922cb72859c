#include "formats/scaffold/scaffold_test_util.h"

#include <zip.h>

#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>

namespace ugs::scaffold_test {
namespace {

namespace fs = std::filesystem;

zip_t* OpenZip(const std::string& path, int flags) {
  int code = 0;
  zip_t* z = zip_open(path.c_str(), flags, &code);
  if (z == nullptr) ADD_FAILURE() << "libzip cannot open " << path << " (error " << code << ")";
  return z;
}

zip_int64_t FindSuffix(zip_t* z, const std::string& suffix) {
  const zip_int64_t n = zip_get_num_entries(z, 0);
  for (zip_int64_t i = 0; i < n; ++i) {
    const std::string name = zip_get_name(z, static_cast<zip_uint64_t>(i), 0);
    const std::size_t slash = name.find('/');
    if (slash != std::string::npos && name.substr(slash + 1) == suffix) return i;
  }
  ADD_FAILURE() << "no entry */" << suffix;
  return -1;
}

void Close(zip_t* z, const std::string& path) {
  if (zip_close(z) != 0) {
    ADD_FAILURE() << "libzip cannot write " << path << ": " << zip_strerror(z);
    zip_discard(z);
  }
}

// A malloc'ed copy that libzip frees after writing the archive.
zip_source_t* Source(zip_t* z, std::string_view bytes) {
  if (bytes.empty()) return zip_source_buffer(z, nullptr, 0, 0);  // libzip would not free an empty buffer
  void* copy = std::malloc(bytes.size());
  std::memcpy(copy, bytes.data(), bytes.size());
  return zip_source_buffer(z, copy, bytes.size(), 1);
}

}  // namespace

std::string FixturePath(const std::string& relative) {
  return std::string(UGS_SOURCE_DIR) + "/tests/fixtures/scaffold_gs/" + relative;
}

TempDir::TempDir() {
  std::string pattern = (fs::temp_directory_path() / "ugs_scaffold_XXXXXX").string();
  if (mkdtemp(pattern.data()) == nullptr) ADD_FAILURE() << "mkdtemp failed";
  dir_ = pattern;
}

TempDir::~TempDir() {
  std::error_code error;
  fs::remove_all(dir_, error);
}

CaseCopy::CaseCopy(const std::string& case_name) {
  fs::copy(FixturePath(case_name), dir_.Path("case"), fs::copy_options::recursive);
}

std::string ReadFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  EXPECT_TRUE(in) << path;
  std::ostringstream out;
  out << in.rdbuf();
  return out.str();
}

void WriteFile(const std::string& path, std::string_view bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  EXPECT_TRUE(out) << path;
}

void ReplaceInFile(const std::string& path, const std::string& from, const std::string& to) {
  std::string text = ReadFile(path);
  const std::size_t at = text.find(from);
  ASSERT_NE(at, std::string::npos) << from << " not in " << path;
  text.replace(at, from.size(), to);
  WriteFile(path, text);
}

std::string ReadZipEntry(const std::string& zip_path, const std::string& suffix) {
  zip_t* z = OpenZip(zip_path, ZIP_RDONLY);
  if (z == nullptr) return {};
  std::string out;
  if (const zip_int64_t i = FindSuffix(z, suffix); i >= 0) {
    zip_stat_t st;
    zip_stat_index(z, static_cast<zip_uint64_t>(i), 0, &st);
    out.resize(st.size);
    zip_file_t* f = zip_fopen_index(z, static_cast<zip_uint64_t>(i), 0);
    EXPECT_EQ(zip_fread(f, out.data(), st.size), static_cast<zip_int64_t>(st.size));
    zip_fclose(f);
  }
  zip_discard(z);
  return out;
}

void ReplaceZipEntry(const std::string& zip_path, const std::string& suffix, std::string_view bytes) {
  zip_t* z = OpenZip(zip_path, 0);
  if (z == nullptr) return;
  const zip_int64_t i = FindSuffix(z, suffix);
  if (i >= 0 && zip_file_replace(z, static_cast<zip_uint64_t>(i), Source(z, bytes), 0) != 0)
    ADD_FAILURE() << zip_strerror(z);
  Close(z, zip_path);
}

void DeleteZipEntry(const std::string& zip_path, const std::string& suffix) {
  zip_t* z = OpenZip(zip_path, 0);
  if (z == nullptr) return;
  if (const zip_int64_t i = FindSuffix(z, suffix); i >= 0) zip_delete(z, static_cast<zip_uint64_t>(i));
  Close(z, zip_path);
}

void WriteZip(const std::string& path, const std::vector<std::pair<std::string, std::string>>& entries,
              bool deflate) {
  zip_t* z = OpenZip(path, ZIP_CREATE | ZIP_TRUNCATE);
  if (z == nullptr) return;
  for (const auto& [name, bytes] : entries) {
    const zip_int64_t i = zip_file_add(z, name.c_str(), Source(z, bytes), ZIP_FL_OVERWRITE);
    if (i < 0) ADD_FAILURE() << zip_strerror(z);
    else zip_set_file_compression(z, static_cast<zip_uint64_t>(i), deflate ? ZIP_CM_DEFLATE : ZIP_CM_STORE, 0);
  }
  Close(z, path);
}

std::size_t FloatPly::Column(const std::string& name) const {
  for (std::size_t i = 0; i < names.size(); ++i)
    if (names[i] == name) return i;
  ADD_FAILURE() << "no property " << name;
  return 0;
}

FloatPly ReadFloatPly(const std::string& path) {
  const std::string bytes = ReadFile(path);
  const std::size_t end = bytes.find("end_header\n");
  EXPECT_NE(end, std::string::npos);
  std::istringstream header(bytes.substr(0, end));
  FloatPly ply;
  std::size_t count = 0;
  for (std::string line; std::getline(header, line);) {
    std::istringstream words(line);
    std::string a, b, c;
    words >> a >> b >> c;
    if (a == "element") count = std::stoul(c);
    if (a == "property") ply.names.push_back(c);
  }
  const char* data = bytes.data() + end + 11;
  ply.rows.assign(count, std::vector<float>(ply.names.size()));
  for (std::size_t i = 0; i < count; ++i)
    std::memcpy(ply.rows[i].data(), data + i * ply.names.size() * sizeof(float), ply.names.size() * sizeof(float));
  return ply;
}

void WriteFloatPly(const std::string& path, const FloatPly& ply) {
  std::string out = "ply\nformat binary_little_endian 1.0\nelement vertex " + std::to_string(ply.rows.size()) + "\n";
  for (const std::string& name : ply.names) out += "property float " + name + "\n";
  out += "end_header\n";
  for (const auto& row : ply.rows) out += FloatBytes(row);
  WriteFile(path, out);
}

std::string FloatBytes(const std::vector<float>& values) {
  std::string out(values.size() * sizeof(float), '\0');
  std::memcpy(out.data(), values.data(), out.size());  // the test machines are little-endian
  return out;
}

PickleWriter& PickleWriter::Proto(int version) {
  bytes_ += '\x80';
  bytes_ += static_cast<char>(version);
  return *this;
}

PickleWriter& PickleWriter::Op(unsigned char opcode) {
  bytes_ += static_cast<char>(opcode);
  return *this;
}

PickleWriter& PickleWriter::Raw(std::string_view bytes) {
  bytes_ += bytes;
  return *this;
}

PickleWriter& PickleWriter::Global(const std::string& module, const std::string& name) {
  bytes_ += 'c' + module + '\n' + name + '\n';
  return *this;
}

PickleWriter& PickleWriter::Str(const std::string& s) {
  bytes_ += 'X';
  const std::uint32_t n = static_cast<std::uint32_t>(s.size());
  for (int i = 0; i < 4; ++i) bytes_ += static_cast<char>((n >> (8 * i)) & 0xff);
  bytes_ += s;
  return *this;
}

PickleWriter& PickleWriter::Int(std::int64_t v) {
  if (v >= 0 && v < 256) {
    bytes_ += 'K';
    bytes_ += static_cast<char>(v);
  } else if (v >= 0 && v < 65536) {
    bytes_ += 'M';
    bytes_ += static_cast<char>(v & 0xff);
    bytes_ += static_cast<char>(v >> 8);
  } else if (v >= INT32_MIN && v <= INT32_MAX) {
    bytes_ += 'J';
    const auto u = static_cast<std::uint32_t>(static_cast<std::int32_t>(v));
    for (int i = 0; i < 4; ++i) bytes_ += static_cast<char>((u >> (8 * i)) & 0xff);
  } else {  // LONG1 of 8 bytes
    bytes_ += '\x8a';
    bytes_ += '\x08';
    const auto u = static_cast<std::uint64_t>(v);
    for (int i = 0; i < 8; ++i) bytes_ += static_cast<char>((u >> (8 * i)) & 0xff);
  }
  return *this;
}

PickleWriter& PickleWriter::Put(int memo) {
  bytes_ += 'q';
  bytes_ += static_cast<char>(memo);
  return *this;
}

PickleWriter& PickleWriter::GetMemo(int memo) {
  bytes_ += 'h';
  bytes_ += static_cast<char>(memo);
  return *this;
}

PickleWriter& PickleWriter::IntTuple(const std::vector<std::int64_t>& values) {
  Op('(');
  for (std::int64_t v : values) Int(v);
  return Op('t');
}

PickleWriter& PickleWriter::Tensor(const std::string& key, std::int64_t numel, std::int64_t offset,
                                   const std::vector<std::int64_t>& sizes, const std::vector<std::int64_t>& strides,
                                   const std::string& storage_type, const std::string& location) {
  Global("torch._utils", "_rebuild_tensor_v2");
  Op('(');
  Op('(').Str("storage").Global("torch", storage_type).Str(key).Str(location).Int(numel).Op('t').Op('Q');
  Int(offset).IntTuple(sizes).IntTuple(strides).Op(0x89);
  Global("collections", "OrderedDict").Op(')').Op('R');
  return Op('t').Op('R');
}

std::string PickleWriter::Stop() {
  bytes_ += '.';
  return bytes_;
}

}  // namespace ugs::scaffold_test
