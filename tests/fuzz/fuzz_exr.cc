// libFuzzer target: ugs::ReadExr (OpenEXR; uncertainty and depth pictures).
#include "fuzz_util.h"
#include "ugs/formats/image.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = ugs::fuzz::WriteScratch("in.exr", ugs::fuzz::AsView(data, size));
  ugs::fuzz::Run([&] {
    int width = 0, height = 0;
    (void)ugs::ReadExr(path, &width, &height);
  });
  return 0;
}
