// libFuzzer target: Scaffold-GS's cfg_args (a Python Namespace repr), parsed
// and turned into a config, in memory.
#include "cfg_args.h"
#include "fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  ugs::fuzz::Run([&] {
    const auto args = ugs::cfg_args::ParseNamespace(ugs::fuzz::AsView(data, size), "cfg_args");
    (void)ugs::cfg_args::ConfigFromNamespace(args, "cfg_args");
  });
  return 0;
}
