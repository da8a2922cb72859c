// Helpers shared by the camera / image format tests.
#pragma once

#include <filesystem>
#include <string>

namespace ugs::test {

// A fresh folder under the system temp dir, removed with everything in it
// when the object goes away.
class TempDir {
 public:
  TempDir();
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;

  const std::filesystem::path& path() const { return path_; }
  // path() / relative as a string, creating parent folders.
  std::string File(const std::string& relative) const;

 private:
  std::filesystem::path path_;
};

void WriteText(const std::string& path, const std::string& text);
std::string ReadText(const std::string& path);

// The real-data folder (env UGS_SHARED_DATA, else the configured one).
std::filesystem::path SharedDataDir();

}  // namespace ugs::test
