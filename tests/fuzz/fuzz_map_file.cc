// libFuzzer target: ugs::ReadMapFile (the OpenVDB map file, its metadata,
// point grid and field) on arbitrary OpenVDB content. The harness seals the
// input with a valid integrity trailer itself, as a deliberately crafted file
// would be: the CRC only proves the bytes are those written, so everything
// behind it must hold against hostile content (docs/map-format.md). The seal
// check itself is covered by tests/formats/map/map_errors_test.cc.
#include <tbb/global_control.h>
#include <zlib.h>

#include "fuzz_util.h"
#include "ugs/formats/map_file.h"

namespace {

void PutLittleEndian(std::string& out, std::uint64_t value, int bytes) {
  for (int i = 0; i < bytes; ++i) out.push_back(static_cast<char>((value >> (8 * i)) & 0xff));
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  // One thread: OpenVDB's parallel loops cost more in thread wake-ups than a
  // small map's work, and a fuzzer wants executions, not throughput.
  static const tbb::global_control one_thread(tbb::global_control::max_allowed_parallelism, 1);
  std::string sealed(reinterpret_cast<const char*>(data), size);
  sealed += "UGSMAPCK";
  PutLittleEndian(sealed, size, 8);
  PutLittleEndian(sealed, crc32(0, data, static_cast<uInt>(size)), 4);
  const std::string path = ugs::fuzz::WriteScratch("map.vdb", sealed);
  ugs::fuzz::Run([&] {
    ugs::UncertaintyField field;
    (void)ugs::ReadMapFile(path, &field);
  });
  return 0;
}
