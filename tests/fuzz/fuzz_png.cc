// libFuzzer target: ugs::ReadImage on a .png (OpenCV's decoder, then the
// project's channel and depth handling).
#include "fuzz_util.h"
#include "ugs/formats/image.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = ugs::fuzz::WriteScratch("in.png", ugs::fuzz::AsView(data, size));
  ugs::fuzz::Run([&] { (void)ugs::ReadImage(path); });
  return 0;
}
