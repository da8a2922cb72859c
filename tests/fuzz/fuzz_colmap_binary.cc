// libFuzzer target: ugs::ReadColmapModel on cameras.bin, images.bin and
// points3D.bin, separated by the line "|COLMAP|" in the input (fuzz_colmap.h).
#include "fuzz_colmap.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  ugs::fuzz::RunColmap(ugs::fuzz::AsView(data, size), "|COLMAP|", ".bin");
  return 0;
}
