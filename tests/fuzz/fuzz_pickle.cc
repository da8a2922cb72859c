// libFuzzer target: the pickle machine (data.pkl of TorchScript and
// torch.save archives), in memory.
#include "fuzz_util.h"
#include "pickle.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  ugs::fuzz::Run([&] {
    const ugs::pickle::Document document =
        ugs::pickle::Parse(ugs::fuzz::AsView(data, size), "fuzz.pt", "data.pkl");
    (void)document.root().Describe();
  });
  return 0;
}
