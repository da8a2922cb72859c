#include "formats/splats/splat_test_util.h"

#include <unistd.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <bit>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <random>
#include <sstream>
#include <stdexcept>

namespace ugs::test {
namespace {

void AppendLe(std::string& out, std::uint64_t value, int bytes) {
  for (int i = 0; i < bytes; ++i) out.push_back(static_cast<char>((value >> (8 * i)) & 0xff));
}

std::uint32_t Crc32(std::string_view data) {
  std::uint32_t crc = 0xffffffffu;
  for (unsigned char byte : data) {
    crc ^= byte;
    for (int bit = 0; bit < 8; ++bit) crc = (crc >> 1) ^ (0xedb88320u & (0u - (crc & 1u)));
  }
  return ~crc;
}

// One value of the given PLY type, in the given byte order.
void AppendBinary(std::string& out, const std::string& type, double value, bool big_endian) {
  char bytes[8];
  std::size_t size = 0;
  auto store = [&](auto typed) {
    size = sizeof(typed);
    std::memcpy(bytes, &typed, size);
  };
  if (type == "char" || type == "int8")
    store(static_cast<std::int8_t>(value));
  else if (type == "uchar" || type == "uint8")
    store(static_cast<std::uint8_t>(value));
  else if (type == "short" || type == "int16")
    store(static_cast<std::int16_t>(value));
  else if (type == "ushort" || type == "uint16")
    store(static_cast<std::uint16_t>(value));
  else if (type == "int" || type == "int32")
    store(static_cast<std::int32_t>(value));
  else if (type == "uint" || type == "uint32")
    store(static_cast<std::uint32_t>(value));
  else if (type == "float" || type == "float32")
    store(static_cast<float>(value));
  else if (type == "double" || type == "float64")
    store(value);
  else
    throw std::invalid_argument("BuildPly: unknown type " + type);
  if (big_endian != (std::endian::native == std::endian::big)) std::reverse(bytes, bytes + size);
  out.append(bytes, size);
}

std::string AsciiValue(const std::string& type, double value) {
  char buffer[64];
  if (type == "float" || type == "float32") {
    std::snprintf(buffer, sizeof(buffer), "%.9g", value);
  } else if (type == "double" || type == "float64") {
    std::snprintf(buffer, sizeof(buffer), "%.17g", value);
  } else {
    std::snprintf(buffer, sizeof(buffer), "%lld", static_cast<long long>(value));
  }
  return buffer;
}

}  // namespace

TempDir::TempDir() {
  static std::atomic<int> counter{0};
  dir_ = std::filesystem::temp_directory_path() /
         ("ugs_splat_test_" + std::to_string(::getpid()) + "_" + std::to_string(counter++));
  std::filesystem::remove_all(dir_);
  std::filesystem::create_directories(dir_);
}

TempDir::~TempDir() {
  std::error_code ignored;
  std::filesystem::remove_all(dir_, ignored);
}

void WriteFile(const std::string& path, std::string_view bytes) {
  std::ofstream out(path, std::ios::binary);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  if (!out) throw std::runtime_error("cannot write " + path);
}

std::string ReadFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream bytes;
  bytes << in.rdbuf();
  return bytes.str();
}

std::string SharedSplatPath(const std::string& name) {
  const char* env = std::getenv("UGS_SHARED_DATA");
  const std::filesystem::path root = env != nullptr && *env != '\0' ? env : UGS_SHARED_DATA_DIR;
  const std::filesystem::path path = root / "splats" / name;
  return std::filesystem::is_regular_file(path) ? path.string() : std::string();
}

GaussianCloud RandomCloud(std::size_t n, int sh_degree, std::uint32_t seed) {
  std::mt19937 rng(seed);
  auto uniform = [&rng](float lo, float hi) {
    return std::uniform_real_distribution<float>(lo, hi)(rng);
  };
  GaussianCloud cloud;
  cloud.sh_degree = sh_degree;
  cloud.resize(n);
  for (float& v : cloud.means) v = uniform(-5.0f, 5.0f);
  for (float& v : cloud.log_scales) v = uniform(-6.0f, -1.0f);
  for (float& v : cloud.rotations) v = uniform(-1.0f, 1.0f);
  for (float& v : cloud.opacity_logits) v = uniform(-4.0f, 4.0f);
  const std::size_t k = static_cast<std::size_t>(cloud.num_sh_coefficients());
  for (std::size_t i = 0; i < cloud.sh.size(); ++i) {
    const bool dc = (i / 3) % k == 0;
    cloud.sh[i] = dc ? uniform(-1.5f, 1.5f) : uniform(-0.5f, 0.5f);
  }
  return cloud;
}

std::string BuildPly(const std::vector<PlyElementSpec>& elements, PlyEncoding encoding) {
  static constexpr const char* kFormats[] = {"ascii", "binary_little_endian", "binary_big_endian"};
  std::string out = "ply\nformat ";
  out += kFormats[static_cast<int>(encoding)];
  out += " 1.0\ncomment written by the splat tests\n";
  for (const PlyElementSpec& element : elements) {
    out += "element " + element.name + " " + std::to_string(element.rows.size()) + "\n";
    for (const PlyColumn& column : element.columns)
      out += "property " + column.type + " " + column.name + "\n";
  }
  out += "end_header\n";
  for (const PlyElementSpec& element : elements) {
    for (const std::vector<double>& row : element.rows) {
      for (std::size_t c = 0; c < element.columns.size(); ++c) {
        const std::string& type = element.columns[c].type;
        if (encoding == PlyEncoding::kAscii) {
          out += AsciiValue(type, row[c]);
          out += c + 1 == element.columns.size() ? "\n" : " ";
        } else {
          AppendBinary(out, type, row[c], encoding == PlyEncoding::kBigEndian);
        }
      }
    }
  }
  return out;
}

std::vector<std::string> InriaPropertyNames(int sh_degree, bool normals) {
  std::vector<std::string> names = {"x", "y", "z"};
  if (normals) names.insert(names.end(), {"nx", "ny", "nz"});
  names.insert(names.end(), {"f_dc_0", "f_dc_1", "f_dc_2"});
  for (int j = 0; j < 3 * (NumShCoefficients(sh_degree) - 1); ++j)
    names.push_back("f_rest_" + std::to_string(j));
  names.insert(names.end(),
               {"opacity", "scale_0", "scale_1", "scale_2", "rot_0", "rot_1", "rot_2", "rot_3"});
  return names;
}

PlyElementSpec InriaVertexElement(const GaussianCloud& cloud, const std::vector<std::string>& names,
                                  const std::string& type) {
  PlyElementSpec element{"vertex", {}, {}};
  for (const std::string& name : names) element.columns.push_back({type, name});
  const std::size_t k = static_cast<std::size_t>(cloud.num_sh_coefficients());
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    std::vector<double> row;
    for (const std::string& name : names) {
      double value = 0.0;
      if (name == "x" || name == "y" || name == "z") {
        value = cloud.means[3 * i + (name[0] - 'x')];
      } else if (name.starts_with("f_dc_")) {
        value = cloud.sh[i * k * 3 + std::stoul(name.substr(5))];
      } else if (name.starts_with("f_rest_")) {
        const std::size_t j = std::stoul(name.substr(7));
        value = cloud.sh[(i * k + j % (k - 1) + 1) * 3 + j / (k - 1)];
      } else if (name == "opacity") {
        value = cloud.opacity_logits[i];
      } else if (name.starts_with("scale_")) {
        value = cloud.log_scales[3 * i + std::stoul(name.substr(6))];
      } else if (name.starts_with("rot_")) {
        value = cloud.rotations[4 * i + std::stoul(name.substr(4))];
      }
      row.push_back(value);
    }
    element.rows.push_back(std::move(row));
  }
  return element;
}

std::string ReplaceOnce(std::string text, std::string_view from, std::string_view to) {
  const std::size_t at = text.find(from);
  if (at == std::string::npos)
    throw std::invalid_argument("ReplaceOnce: \"" + std::string(from) + "\" not found");
  return text.replace(at, from.size(), to);
}

std::string GzipStored(std::string_view data) {
  std::string out = {'\x1f', '\x8b', '\x08', '\0', '\0', '\0', '\0', '\0', '\0', '\xff'};
  std::size_t pos = 0;
  do {
    const std::size_t len = std::min<std::size_t>(data.size() - pos, 65535);
    const bool final = pos + len == data.size();
    out.push_back(final ? '\x01' : '\x00');  // BFINAL, BTYPE 00 (stored)
    AppendLe(out, len, 2);
    AppendLe(out, ~len & 0xffff, 2);
    out.append(data.substr(pos, len));
    pos += len;
  } while (pos < data.size());
  AppendLe(out, Crc32(data), 4);
  AppendLe(out, data.size() & 0xffffffffu, 4);
  return out;
}

std::string ZstdRawFrame(std::string_view data) {
  std::string out;
  AppendLe(out, 0xFD2FB528u, 4);
  out.push_back('\xa0');  // single segment, 4-byte content size, no checksum
  AppendLe(out, data.size(), 4);
  constexpr std::size_t kMaxBlock = 128 * 1024;
  std::size_t pos = 0;
  do {
    const std::size_t len = std::min(data.size() - pos, kMaxBlock);
    const bool last = pos + len == data.size();
    AppendLe(out, (len << 3) | (last ? 1u : 0u), 3);  // block type 0: raw
    out.append(data.substr(pos, len));
    pos += len;
  } while (pos < data.size());
  return out;
}

double MaxAbsDiff(const std::vector<float>& a, const std::vector<float>& b) {
  if (a.size() != b.size()) return INFINITY;
  double worst = 0;
  for (std::size_t i = 0; i < a.size(); ++i)
    worst = std::max(worst, std::fabs(static_cast<double>(a[i]) - b[i]));
  return worst;
}

}  // namespace ugs::test
