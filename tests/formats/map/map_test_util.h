// Helpers for the map file tests: temp dirs, random maps, raw bytes, and the
// integrity trailer of docs/map-format.md written independently of the
// library, so that fixtures built with OpenVDB directly can be sealed.
#pragma once

#include <gtest/gtest.h>

#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "ugs/formats/error.h"
#include "ugs/formats/map_file.h"

namespace ugs::test {

// A fresh directory under the system temp dir, removed on destruction.
class MapTempDir {
 public:
  MapTempDir();
  ~MapTempDir();
  MapTempDir(const MapTempDir&) = delete;
  MapTempDir& operator=(const MapTempDir&) = delete;

  std::string Path(const std::string& name) const { return (dir_ / name).string(); }

 private:
  std::filesystem::path dir_;
};

// The explicit cloud of a map (these tests write explicit maps unless they
// say otherwise).
inline GaussianCloud& Cloud(UncertaintyMap& map) { return std::get<GaussianCloud>(map.model); }
inline const GaussianCloud& Cloud(const UncertaintyMap& map) { return std::get<GaussianCloud>(map.model); }

std::string ReadBytes(const std::string& path);
void WriteBytes(const std::string& path, std::string_view bytes);

// Random raw parameters in a random (not spatial) order, uncertainty in
// [0.01, 1] and, when asked, information = 1 / uncertainty (fixed seed).
UncertaintyMap RandomMap(std::size_t n, int sh_degree, std::uint32_t seed, bool with_information = true);

// A random Scaffold-GS model of n anchors with the config's shapes (MLPs,
// feature bank and embedding as the config asks), per-neural-Gaussian
// uncertainty in [0.01, 1] when asked (fixed seed).
UncertaintyMap RandomScaffoldMap(std::size_t n, const ScaffoldGsConfig& config, std::uint32_t seed,
                                 bool with_uncertainty = true);

// A retrieval index of n views (K = 3 words of 4 values), built by hand:
// distinct poses, intrinsics and names, unit descriptors (fixed seed).
RetrievalIndex RandomRetrievalIndex(std::size_t n, std::uint32_t seed);

// Every provenance field set to something distinctive.
MapProvenance FullProvenance();

// content followed by the trailer: "UGSMAPCK", content length (uint64 LE),
// CRC-32 of content (uint32 LE).
std::string Sealed(std::string_view content);
// The content of a sealed map file (its bytes without the trailer).
std::string Unsealed(const std::string& path);

// Succeeds when fn throws a FormatError for path whose message contains every
// one of parts.
template <typename Fn>
::testing::AssertionResult FailsWith(Fn&& fn, const std::string& path,
                                     const std::vector<std::string_view>& parts) {
  try {
    fn();
  } catch (const FormatError& error) {
    const std::string what = error.what();
    if (error.file() != path || !what.starts_with(path)) {
      return ::testing::AssertionFailure() << "names file \"" << error.file() << "\", not " << path << ": " << what;
    }
    for (std::string_view part : parts) {
      if (what.find(part) == std::string::npos) {
        return ::testing::AssertionFailure() << "\"" << what << "\" does not contain \"" << part << "\"";
      }
    }
    return ::testing::AssertionSuccess() << what;
  } catch (const std::exception& error) {
    return ::testing::AssertionFailure() << "threw a non-FormatError: " << error.what();
  }
  return ::testing::AssertionFailure() << "did not throw";
}

}  // namespace ugs::test
