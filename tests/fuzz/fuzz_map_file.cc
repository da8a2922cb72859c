// libFuzzer target: ugs::ReadMapFile (the OpenVDB map file, its metadata,
// point grid and field) on arbitrary OpenVDB content. The harness seals the
// input with a valid integrity trailer itself, as a deliberately crafted file
// would be: the CRC only proves the bytes are those written, so everything
// behind it must hold against hostile content (docs/map-format.md). The seal
// check itself is covered by tests/formats/map/map_errors_test.cc.
#include <tbb/global_control.h>
#include <cstdlib>
#include <new>
#include <zlib.h>

#include "fuzz_util.h"
#include "ugs/formats/map_file.h"

// OpenVDB sizes some buffers from a length it reads before reading them
// (unzipFromStream's and blosc's int64 block sizes, a grid's unknown-type
// metadata value, up to 4 GiB zero-filled); nothing outside OpenVDB can check
// those first (docs/map-format.md, "Trust model": the file-level metadata is
// walked before OpenVDB sees it, the grids' inner lengths are not). In
// production such an allocation fails (std::bad_alloc, which ReadMapFile turns
// into a FormatError) or is freed when the read that follows runs out of
// content. ASan's operator new aborts instead of throwing, so this target
// replaces it: above kMaxAllocation (256 MiB) it throws, so that the fuzzer keeps
// exploring the rest; below, ASan's malloc serves it and memory really used
// beyond -rss_limit_mb is still a finding (fuzz_map_file.flags lifts
// libFuzzer's per-malloc limit to match).
namespace {
constexpr std::size_t kMaxAllocation = std::size_t{256} << 20;

void* Allocate(std::size_t size) {
  if (size > kMaxAllocation) throw std::bad_alloc();
  if (void* p = std::malloc(size == 0 ? 1 : size)) return p;
  throw std::bad_alloc();
}
}  // namespace

void* operator new(std::size_t size) { return Allocate(size); }
void* operator new[](std::size_t size) { return Allocate(size); }
void* operator new(std::size_t size, const std::nothrow_t&) noexcept {
  return size > kMaxAllocation ? nullptr : std::malloc(size == 0 ? 1 : size);
}
void* operator new[](std::size_t size, const std::nothrow_t&) noexcept {
  return size > kMaxAllocation ? nullptr : std::malloc(size == 0 ? 1 : size);
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
void operator delete(void* p, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete[](void* p, const std::nothrow_t&) noexcept { std::free(p); }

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
