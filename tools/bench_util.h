// Shared by the bench commands.
#pragma once

#include <cstdlib>
#include <string>

namespace ugs::tools {

// The real data folder: $UGS_SHARED_DATA, else the configured default.
inline std::string SharedDataDir() {
  if (const char* env = std::getenv("UGS_SHARED_DATA")) return env;
  return UGS_SHARED_DATA_DIR;
}

}  // namespace ugs::tools
