// libFuzzer target: ugs::ReadCompressedPly on arbitrary bytes.
#include "fuzz_util.h"
#include "ugs/formats/splat_io.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = ugs::fuzz::WriteScratch("in.compressed.ply", ugs::fuzz::AsView(data, size));
  ugs::fuzz::Run([&] { (void)ugs::ReadCompressedPly(path); });
  return 0;
}
