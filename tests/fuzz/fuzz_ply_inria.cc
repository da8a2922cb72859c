// libFuzzer target: ugs::ReadInriaPly on arbitrary bytes.
#include "fuzz_util.h"
#include "ugs/formats/splat_io.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = ugs::fuzz::WriteScratch("in.ply", ugs::fuzz::AsView(data, size));
  ugs::fuzz::Run([&] { (void)ugs::ReadInriaPly(path); });
  return 0;
}
