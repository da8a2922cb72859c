// libFuzzer target: ugs::ReadColmapModel on cameras.txt, images.txt and
// points3D.txt, separated by NUL bytes in the input (fuzz_colmap.h).
#include "fuzz_colmap.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  ugs::fuzz::RunColmap(ugs::fuzz::AsView(data, size), std::string_view("\0", 1), ".txt");
  return 0;
}
