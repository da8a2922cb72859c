// libFuzzer target: a torch.save zip (checkpoints.pth of mode 'unite'): the
// zip, its data.pkl and the tensors' storages, read as Scaffold-GS MLPs of the
// fixtures' default shape (feat_dim 32, n_offsets 10).
#include "fuzz_util.h"
#include "scaffold_parts.h"
#include "ugs/formats/scaffold_gs.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = ugs::fuzz::WriteScratch("checkpoints.pth", ugs::fuzz::AsView(data, size));
  ugs::fuzz::Run([&] {
    ugs::ScaffoldGsModel model;
    ugs::scaffold::ReadUniteMlps(path, &model);
  });
  return 0;
}
