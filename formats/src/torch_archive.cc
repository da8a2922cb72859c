#include "torch_archive.h"

#include <zip.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <sstream>
#include <unordered_map>

#include "ugs/formats/error.h"

namespace ugs::torch_archive {
namespace {

using pickle::Kind;
using pickle::Value;

// data.pkl of a module or a state dict is a few kilobytes; anything beyond
// this is not one and would only cost memory.
constexpr std::uint64_t kMaxPickleBytes = std::uint64_t{16} << 20;
constexpr std::uint64_t kMaxEntryBytes = std::uint64_t{1} << 30;
// Deflate cannot expand data by more than about 1032:1.
constexpr std::uint64_t kMaxDeflateRatio = 1032;
constexpr std::size_t kMaxDims = 8;

std::string LibzipMessage(int code) {
  zip_error_t error;
  zip_error_init_with_code(&error, code);
  std::string message = zip_error_strerror(&error);
  zip_error_fini(&error);
  return message;
}

// The entry's path after its first folder ("cov_mlp/data/3" -> "data/3").
std::string Suffix(const std::string& name) {
  const std::size_t slash = name.find('/');
  return slash == std::string::npos ? name : name.substr(slash + 1);
}

std::string FilePrefix(const std::string& path, std::size_t n) {
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (f == nullptr) return {};
  std::string out(n, '\0');
  out.resize(std::fread(out.data(), 1, n, f));
  std::fclose(f);
  return out;
}

void CheckIsZipFile(const std::string& path) {
  std::error_code error;
  const auto status = std::filesystem::status(path, error);
  if (!std::filesystem::exists(status)) throw FormatError(path, "file", "missing");
  if (!std::filesystem::is_regular_file(status)) throw FormatError(path, "file", "not a regular file");
  const std::string head = FilePrefix(path, 4);
  if (head == std::string("PK\x03\x04", 4) || head == std::string("PK\x05\x06", 4)) return;
  if (!head.empty() && static_cast<unsigned char>(head[0]) == 0x80) {
    throw FormatError(path, "file",
                      "not a zip archive but a bare pickle: the legacy (PyTorch < 1.6) serialization, which this "
                      "reader does not support; re-save it with a newer PyTorch");
  }
  throw FormatError(path, "file",
                    "not a zip archive (" + std::to_string(std::filesystem::file_size(path, error)) +
                        " bytes; TorchScript .pt and torch.save .pth files are zip archives)");
}

const Value* Item(const Value& tuple, std::size_t i) {
  return i < tuple.items.size() ? tuple.items[i] : nullptr;
}

std::vector<std::int64_t> IntTuple(const Value* v, const char* what, const std::string& file,
                                   const std::string& field) {
  if (v == nullptr || v->kind != Kind::kTuple || v->items.size() > kMaxDims)
    throw FormatError(file, field, std::string(what) + " is not a tuple of at most 8 integers");
  std::vector<std::int64_t> out;
  for (const Value* item : v->items) {
    if (item->kind != Kind::kInt || item->integer < 0)
      throw FormatError(file, field, std::string(what) + " holds " + item->Describe() + ", not an integer >= 0");
    out.push_back(item->integer);
  }
  return out;
}

// ('storage', torch.FloatStorage, key, location, numel)
void ParseStorage(const Value* pid, TensorRef* t, const std::string& file, const std::string& field) {
  if (pid == nullptr || pid->kind != Kind::kPersistentId || pid->args == nullptr || pid->args->kind != Kind::kTuple)
    throw FormatError(file, field, "tensor storage is not a persistent id tuple");
  const Value& id = *pid->args;
  const Value* tag = Item(id, 0);
  const Value* type = Item(id, 1);
  const Value* key = Item(id, 2);
  const Value* location = Item(id, 3);
  const Value* numel = Item(id, 4);
  if (tag == nullptr || tag->kind != Kind::kString || tag->text != "storage")
    throw FormatError(file, field, "persistent id is not ('storage', ...)");
  if (type == nullptr || type->kind != Kind::kGlobal)
    throw FormatError(file, field, "storage type is not a global such as torch.FloatStorage");
  if (key == nullptr || key->kind != Kind::kString)
    throw FormatError(file, field, "storage key is not a string");
  if (numel == nullptr || numel->kind != Kind::kInt || numel->integer < 0)
    throw FormatError(file, field, "storage size is not an integer >= 0");
  t->storage_type = type->module == "torch" ? type->name : type->QualifiedName();
  t->storage_key = key->text;
  t->location = location != nullptr && location->kind == Kind::kString ? location->text : "";
  t->storage_numel = numel->integer;
}

std::string FloatText(float value) {
  std::ostringstream out;
  out << value;
  return out.str();
}

}  // namespace

std::string ShapeString(const std::vector<std::int64_t>& shape) {
  std::string out = "[";
  for (std::size_t i = 0; i < shape.size(); ++i) out += (i ? ", " : "") + std::to_string(shape[i]);
  return out + "]";
}

std::string TensorRef::ShapeString() const { return torch_archive::ShapeString(sizes); }

TensorRef ParseTensor(const Value& v, const std::string& file, const std::string& field) {
  const Value* call = &v;
  if (call->kind == Kind::kCall && call->QualifiedName() == "torch._utils._rebuild_parameter" && call->args &&
      !call->args->items.empty()) {
    call = call->args->items[0];  // nn.Parameter(tensor, requires_grad, hooks)
  }
  const std::string name = call->QualifiedName();
  if (call->kind != Kind::kCall || (name != "torch._utils._rebuild_tensor_v2" && name != "torch._utils._rebuild_tensor"))
    throw FormatError(file, field, "is a " + v.Describe() + ", not a tensor (torch._utils._rebuild_tensor_v2)");
  const Value& args = *call->args;
  if (args.items.size() < 4) throw FormatError(file, field, "tensor record has fewer than 4 arguments");
  TensorRef t;
  ParseStorage(args.items[0], &t, file, field);
  if (args.items[1]->kind != Kind::kInt || args.items[1]->integer < 0)
    throw FormatError(file, field, "storage offset is not an integer >= 0");
  t.storage_offset = args.items[1]->integer;
  t.sizes = IntTuple(args.items[2], "size", file, field);
  t.strides = IntTuple(args.items[3], "stride", file, field);
  if (t.sizes.size() != t.strides.size())
    throw FormatError(file, field, "size " + t.ShapeString() + " and stride " + ShapeString(t.strides) +
                                       " have different lengths");
  return t;
}

struct Archive::Zip {
  zip_t* handle = nullptr;
  std::unordered_map<std::string, std::vector<zip_uint64_t>> by_suffix;
  std::uintmax_t file_size = 0;

  ~Zip() {
    if (handle != nullptr) zip_discard(handle);
  }
};

Archive::Archive(const std::string& path) : path_(path), zip_(std::make_unique<Zip>()) {
  CheckIsZipFile(path);
  std::error_code ec;
  zip_->file_size = std::filesystem::file_size(path, ec);
  int code = 0;
  zip_->handle = zip_open(path.c_str(), ZIP_RDONLY | ZIP_CHECKCONS, &code);
  if (zip_->handle == nullptr)
    throw FormatError(path, "file", "truncated or corrupt zip archive (libzip: " + LibzipMessage(code) + ")");
  const zip_int64_t n = zip_get_num_entries(zip_->handle, 0);
  for (zip_int64_t i = 0; i < n; ++i) {
    const char* name = zip_get_name(zip_->handle, static_cast<zip_uint64_t>(i), ZIP_FL_ENC_RAW);
    if (name == nullptr || std::string_view(name).ends_with('/')) continue;
    zip_->by_suffix[Suffix(name)].push_back(static_cast<zip_uint64_t>(i));
  }
  // PyTorch >= 2.1 records the storages' byte order; older archives are little-endian.
  if (zip_->by_suffix.count("byteorder") != 0) {
    const std::string order = ReadEntry("byteorder", "byteorder");
    if (order != "little")
      throw FormatError(path, "byteorder", "storages are stored '" + order.substr(0, 16) + "'-endian, not little-endian");
  }
  const std::string bytes = ReadEntry("data.pkl", "data.pkl");
  const auto& index = zip_->by_suffix.at("data.pkl").front();
  pickle_ = pickle::Parse(bytes, path, zip_get_name(zip_->handle, index, ZIP_FL_ENC_RAW));
}

Archive::~Archive() = default;

std::string Archive::ReadEntry(const std::string& suffix, const std::string& field) const {
  const auto found = zip_->by_suffix.find(suffix);
  if (found == zip_->by_suffix.end())
    throw FormatError(path_, field, "the archive has no entry <folder>/" + suffix);
  if (found->second.size() > 1)
    throw FormatError(path_, field, "the archive has " + std::to_string(found->second.size()) +
                                        " entries <folder>/" + suffix + " in different folders");
  const zip_uint64_t index = found->second.front();
  const std::string name = zip_get_name(zip_->handle, index, ZIP_FL_ENC_RAW);
  zip_stat_t st;
  zip_stat_init(&st);
  if (zip_stat_index(zip_->handle, index, 0, &st) != 0 || !(st.valid & ZIP_STAT_SIZE) ||
      !(st.valid & ZIP_STAT_COMP_SIZE))
    throw FormatError(path_, field, "cannot stat entry " + name + ": " + zip_strerror(zip_->handle));
  // Bound the allocation by what the file can hold before trusting the directory.
  const std::uint64_t limit = suffix == "data.pkl" ? kMaxPickleBytes : kMaxEntryBytes;
  const bool stored = (st.valid & ZIP_STAT_COMP_METHOD) && st.comp_method == ZIP_CM_STORE;
  const std::uint64_t plausible = stored ? st.comp_size : st.comp_size * kMaxDeflateRatio + 1024;
  if (st.size > limit || st.size > plausible || st.comp_size > zip_->file_size)
    throw FormatError(path_, field, "entry " + name + " claims " + std::to_string(st.size) +
                                        " bytes, more than the archive can hold");
  zip_file_t* file = zip_fopen_index(zip_->handle, index, 0);
  if (file == nullptr) throw FormatError(path_, field, "cannot open entry " + name + ": " + zip_strerror(zip_->handle));
  std::string bytes(st.size, '\0');
  std::uint64_t got = 0;
  zip_int64_t r = 1;
  while (got < st.size && (r = zip_fread(file, bytes.data() + got, st.size - got)) > 0) got += r;
  char extra;
  // One more read reaches the end of the entry, where libzip checks the CRC.
  if (r > 0) r = zip_fread(file, &extra, 1);
  const std::string message = r < 0 ? zip_file_strerror(file) : "";
  zip_fclose(file);
  if (r < 0 || got != st.size)
    throw FormatError(path_, field, "cannot read entry " + name + " (" +
                                        (r < 0 ? "libzip: " + message : "short read, truncated?") + ")");
  if (r != 0) throw FormatError(path_, field, "entry " + name + " is longer than its directory record");
  return bytes;
}

std::vector<float> Archive::ReadFloats(const TensorRef& t, const std::string& field) const {
  if (t.storage_type != "FloatStorage")
    throw FormatError(path_, field, "dtype is torch." + t.storage_type + ", expected torch.FloatStorage (float32)");
  if (t.storage_offset >= t.storage_numel && t.storage_numel > 0)
    throw FormatError(path_, field, "storage offset " + std::to_string(t.storage_offset) + " is beyond the storage of " +
                                        std::to_string(t.storage_numel) + " elements");
  // Largest element index: offset + sum (size - 1) * stride, each step checked
  // against numel in a form that cannot overflow.
  std::int64_t count = 1, last = t.storage_offset;
  for (std::size_t d = 0; d < t.sizes.size(); ++d) {
    const std::int64_t size = t.sizes[d], stride = t.strides[d];
    if (size == 0) return {};
    if (stride > 0 && (size - 1) > (t.storage_numel - 1 - last) / stride)
      throw FormatError(path_, field, "shape " + t.ShapeString() + " with stride " + ShapeString(t.strides) +
                                          " and offset " + std::to_string(t.storage_offset) +
                                          " reaches beyond the storage of " + std::to_string(t.storage_numel) +
                                          " elements");
    last += (size - 1) * stride;
    if (count > (std::int64_t{1} << 28) / size)
      throw FormatError(path_, field, "shape " + t.ShapeString() + " is implausibly large");
    count *= size;
  }
  if (last >= t.storage_numel)
    throw FormatError(path_, field, "storage offset " + std::to_string(t.storage_offset) + " is beyond the storage of " +
                                        std::to_string(t.storage_numel) + " elements");
  const std::string bytes = ReadEntry("data/" + t.storage_key, field);
  if (bytes.size() != static_cast<std::uint64_t>(t.storage_numel) * sizeof(float))
    throw FormatError(path_, field, "storage data/" + t.storage_key + " holds " + std::to_string(bytes.size()) +
                                        " bytes, expected " + std::to_string(t.storage_numel) + " floats (" +
                                        std::to_string(t.storage_numel * 4) + " bytes)");
  std::vector<float> out(static_cast<std::size_t>(count));
  std::vector<std::int64_t> index(t.sizes.size(), 0);
  for (std::int64_t flat = 0; flat < count; ++flat) {
    std::int64_t element = t.storage_offset;
    for (std::size_t d = 0; d < index.size(); ++d) element += index[d] * t.strides[d];
    std::uint32_t bits;
    std::memcpy(&bits, bytes.data() + element * sizeof(float), sizeof bits);
    if constexpr (std::endian::native == std::endian::big) bits = __builtin_bswap32(bits);
    const float value = std::bit_cast<float>(bits);
    if (!std::isfinite(value))
      throw FormatError(path_, field, "element " + std::to_string(flat) + " (index " + ShapeString(index) + ") is " +
                                          FloatText(value) + ", not a finite number");
    out[static_cast<std::size_t>(flat)] = value;
    for (std::size_t d = index.size(); d-- > 0;) {  // row-major increment
      if (++index[d] < t.sizes[d]) break;
      index[d] = 0;
    }
  }
  return out;
}

}  // namespace ugs::torch_archive
