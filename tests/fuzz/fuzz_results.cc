// libFuzzer target: ugs::ReadResults on arbitrary bytes.
#include "fuzz_util.h"
#include "ugs/formats/results.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = ugs::fuzz::WriteScratch("R.json", ugs::fuzz::AsView(data, size));
  ugs::fuzz::Run([&] { (void)ugs::ReadResults(path); });
  return 0;
}
