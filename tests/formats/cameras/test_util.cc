#include "test_util.h"

#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>
#include <random>
#include <sstream>

namespace ugs::test {

TempDir::TempDir() {
  std::random_device seed;
  const std::string name = "ugs_cameras_test_" + std::to_string(seed()) + "_" +
                           ::testing::UnitTest::GetInstance()->current_test_info()->name();
  path_ = std::filesystem::temp_directory_path() / name;
  std::filesystem::create_directories(path_);
}

TempDir::~TempDir() {
  std::error_code ignored;
  std::filesystem::remove_all(path_, ignored);
}

std::string TempDir::File(const std::string& relative) const {
  const std::filesystem::path file = path_ / relative;
  std::filesystem::create_directories(file.parent_path());
  return file.string();
}

void WriteText(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out << text;
  if (!out) throw std::runtime_error("cannot write test file " + path);
}

std::string ReadText(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

std::filesystem::path SharedDataDir() {
  if (const char* env = std::getenv("UGS_SHARED_DATA"); env != nullptr && *env != '\0') {
    return env;
  }
  return UGS_SHARED_DATA_DIR;
}

}  // namespace ugs::test
