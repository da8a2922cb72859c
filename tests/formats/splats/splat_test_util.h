// Helpers for the splat reader tests: temp dirs, the real-data folder, and
// hand-built fixtures (PLY, gzip, zstd) written independently of the readers
// under test.
#pragma once

#include <gtest/gtest.h>

#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "ugs/formats/error.h"
#include "ugs/formats/gaussians.h"

namespace ugs::test {

// A fresh directory under the system temp dir, removed on destruction.
class TempDir {
 public:
  TempDir();
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;

  std::string Path(const std::string& name) const { return (dir_ / name).string(); }

 private:
  std::filesystem::path dir_;
};

void WriteFile(const std::string& path, std::string_view bytes);
std::string ReadFile(const std::string& path);

// Path of a file in the real splat folder (UGS_SHARED_DATA overrides the
// build's UGS_SHARED_DATA_DIR), or "" when it is absent.
std::string SharedSplatPath(const std::string& name);

// Plausible random raw parameters (fixed seed: reproducible).
GaussianCloud RandomCloud(std::size_t n, int sh_degree, std::uint32_t seed);

// A PLY element to write by hand: typed columns and one row of values each.
struct PlyColumn {
  std::string type;  // PLY type name as written in the header
  std::string name;
};
struct PlyElementSpec {
  std::string name;
  std::vector<PlyColumn> columns;
  std::vector<std::vector<double>> rows;
};
enum class PlyEncoding { kAscii, kLittleEndian, kBigEndian };

std::string BuildPly(const std::vector<PlyElementSpec>& elements, PlyEncoding encoding);

// The INRIA property names for a cloud: x y z [nx ny nz] f_dc_0..2 f_rest_*
// opacity scale_0..2 rot_0..3.
std::vector<std::string> InriaPropertyNames(int sh_degree, bool normals);
// A vertex element holding cloud in the named properties (any order; nx ny
// nz are zero), each of the given type.
PlyElementSpec InriaVertexElement(const GaussianCloud& cloud, const std::vector<std::string>& names,
                                  const std::string& type = "float");

// Replaces the first occurrence of from (which must exist).
std::string ReplaceOnce(std::string text, std::string_view from, std::string_view to);

// gzip member with stored (uncompressed) deflate blocks and a correct CRC.
std::string GzipStored(std::string_view data);
// zstd frame of raw (uncompressed) blocks.
std::string ZstdRawFrame(std::string_view data);

// Succeeds when fn throws a FormatError for path whose message contains every
// one of parts (the field, the offending value, ...).
template <typename Fn>
::testing::AssertionResult FailsWith(Fn&& fn, const std::string& path,
                                     const std::vector<std::string_view>& parts) {
  try {
    fn();
  } catch (const FormatError& error) {
    const std::string what = error.what();
    if (error.file() != path || !what.starts_with(path)) {
      return ::testing::AssertionFailure()
             << "names file \"" << error.file() << "\", not " << path << ": " << what;
    }
    for (std::string_view part : parts) {
      if (what.find(part) == std::string::npos) {
        return ::testing::AssertionFailure()
               << "\"" << what << "\" does not contain \"" << part << "\"";
      }
    }
    return ::testing::AssertionSuccess() << what;
  } catch (const std::exception& error) {
    return ::testing::AssertionFailure() << "threw a non-FormatError: " << error.what();
  }
  return ::testing::AssertionFailure() << "did not throw";
}

// Max |a - b| over two equally long arrays.
double MaxAbsDiff(const std::vector<float>& a, const std::vector<float>& b);

}  // namespace ugs::test
