// libFuzzer target: ugs::ReadInriaCamerasJson on arbitrary bytes (with its
// reading of Python's NaN / Infinity).
#include "fuzz_util.h"
#include "ugs/formats/inria_cameras.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = ugs::fuzz::WriteScratch("cameras.json", ugs::fuzz::AsView(data, size));
  ugs::fuzz::Run([&] { (void)ugs::ReadInriaCamerasJson(path); });
  return 0;
}
