// libFuzzer target: ugs::ReadQueries on arbitrary bytes.
#include "fuzz_util.h"
#include "ugs/formats/queries.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = ugs::fuzz::WriteScratch("Q.json", ugs::fuzz::AsView(data, size));
  ugs::fuzz::Run([&] { (void)ugs::ReadQueries(path); });
  return 0;
}
