// The COLMAP targets read a model folder of three files from one input: the
// input is split at the first two occurrences of a separator into cameras,
// images and points3D (points3D is left out when the input has no second
// separator, as some exporters write none).
#pragma once

#include <filesystem>

#include "fuzz_util.h"
#include "ugs/formats/camera_set.h"

namespace ugs::fuzz {

inline void RunColmap(std::string_view input, std::string_view separator, const char* extension) {
  const std::filesystem::path folder = ScratchDir() / "colmap";
  std::filesystem::remove_all(folder);
  std::filesystem::create_directories(folder);
  const char* stems[] = {"cameras", "images", "points3D"};
  for (int i = 0; i < 3; ++i) {
    std::string_view part = input;
    const std::size_t at = input.find(separator);
    if (i < 2 && at != std::string_view::npos) {
      part = input.substr(0, at);
      input.remove_prefix(at + separator.size());
    } else {
      input = {};
    }
    if (i == 2 && part.empty()) break;
    WriteScratch(std::string("colmap/") + stems[i] + extension, part);
    if (input.empty() && i < 1) break;  // no images file: the reader names it
  }
  Run([&] { (void)ReadColmapModel(folder.string()); });
}

}  // namespace ugs::fuzz
