// Shared by the libFuzzer targets: most readers take a path, so the input is
// written to a per-process scratch file first. A reader may refuse the input
// with any std::exception that names the problem; only a std::bad_alloc (a
// size that was not checked before allocating) or a sanitizer report is a
// finding. Sizes libFuzzer's -malloc_limit_mb refuses also crash the target.
#pragma once

#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <new>
#include <string>
#include <string_view>

namespace ugs::fuzz {

// A folder of this process's own under /dev/shm (memory, not the disk) when
// it exists, else the temp folder. Removed at exit.
inline const std::filesystem::path& ScratchDir() {
  static const std::filesystem::path dir = [] {
    const std::filesystem::path base =
        std::filesystem::is_directory("/dev/shm") ? "/dev/shm" : std::filesystem::temp_directory_path();
    std::filesystem::path d = base / ("ugs-fuzz-" + std::to_string(getpid()));
    std::filesystem::create_directories(d);
    std::atexit([] {
      std::error_code ignored;
      std::filesystem::remove_all(ScratchDir(), ignored);
    });
    return d;
  }();
  return dir;
}

inline std::string WriteScratch(const std::string& name, std::string_view bytes) {
  const std::filesystem::path path = ScratchDir() / name;
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), std::streamsize(bytes.size()));
  out.close();
  if (!out) {
    std::fprintf(stderr, "fuzz: cannot write %s\n", path.c_str());
    std::abort();
  }
  return path.string();
}

inline std::string_view AsView(const uint8_t* data, size_t size) {
  return {reinterpret_cast<const char*>(data), size};
}

// Runs read; a refusal by exception is fine, an unchecked allocation is not.
template <typename Read>
void Run(Read read) {
  try {
    read();
  } catch (const std::bad_alloc& e) {
    std::fprintf(stderr, "fuzz: std::bad_alloc escaped the reader: %s\n", e.what());
    std::abort();
  } catch (const std::exception&) {
  }
}

}  // namespace ugs::fuzz
