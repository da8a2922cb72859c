// libFuzzer target: ugs::ReadCameraJson on arbitrary bytes.
#include "fuzz_util.h"
#include "ugs/formats/camera_set.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = ugs::fuzz::WriteScratch("CAMERA.json", ugs::fuzz::AsView(data, size));
  ugs::fuzz::Run([&] { (void)ugs::ReadCameraJson(path); });
  return 0;
}
