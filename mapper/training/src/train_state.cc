#include "ugs/training/train_state.h"

#include <cstring>
#include <filesystem>
#include <fstream>
#include <stdexcept>

#include "ugs/formats/error.h"

namespace ugs {
namespace {

constexpr char kMagic[8] = {'U', 'G', 'S', 'T', 'R', 'A', 'I', 'N'};
constexpr uint32_t kVersion = 1;
enum Kind : uint8_t { kFloat32 = 0, kInt64 = 1, kFloat64 = 2 };

template <typename T>
void Put(std::ofstream& out, const T& value) {
  out.write(reinterpret_cast<const char*>(&value), sizeof value);
}

template <typename T>
void PutEntry(std::ofstream& out, Kind kind, const std::string& name, const std::vector<T>& values) {
  Put(out, static_cast<uint8_t>(kind));
  Put(out, static_cast<uint32_t>(name.size()));
  out.write(name.data(), static_cast<std::streamsize>(name.size()));
  Put(out, static_cast<uint64_t>(values.size()));
  out.write(reinterpret_cast<const char*>(values.data()), static_cast<std::streamsize>(values.size() * sizeof(T)));
}

class Reader {
 public:
  Reader(const std::string& path) : path_(path), in_(path, std::ios::binary) {
    if (!in_) throw FormatError(path, "file", "cannot open");
    in_.seekg(0, std::ios::end);
    size_ = static_cast<uint64_t>(in_.tellg());
    in_.seekg(0);
  }
  template <typename T>
  T Get(const char* field) {
    T value{};
    Bytes(&value, sizeof value, field);
    return value;
  }
  void Bytes(void* data, uint64_t n, const std::string& field) {
    if (n > size_ - Position()) throw FormatError(path_, field, "truncated (the file ends early)");
    in_.read(static_cast<char*>(data), static_cast<std::streamsize>(n));
    if (!in_) throw FormatError(path_, field, "truncated (the file ends early)");
  }
  template <typename T>
  std::vector<T> Values(const std::string& name) {
    const uint64_t n = Get<uint64_t>("count");
    if (n > (size_ - Position()) / sizeof(T))
      throw FormatError(path_, name, std::to_string(n) + " values do not fit in the rest of the file");
    std::vector<T> values(n);
    Bytes(values.data(), n * sizeof(T), name);
    return values;
  }
  uint64_t Position() { return static_cast<uint64_t>(in_.tellg()); }
  uint64_t size() const { return size_; }

 private:
  std::string path_;
  std::ifstream in_;
  uint64_t size_ = 0;
};

template <typename T>
const std::vector<T>& Find(const std::map<std::string, std::vector<T>>& entries, const std::string& name,
                           long long n, const std::string& model) {
  auto it = entries.find(name);
  if (it == entries.end()) throw std::invalid_argument("training state (" + model + "): no entry " + name);
  if (n >= 0 && it->second.size() != static_cast<std::size_t>(n))
    throw std::invalid_argument("training state (" + model + "): " + name + " holds " +
                                std::to_string(it->second.size()) + " values, expected " + std::to_string(n));
  return it->second;
}

}  // namespace

const std::vector<float>& TrainState::Floats(const std::string& name, long long n) const {
  return Find(floats, name, n, model);
}
const std::vector<int64_t>& TrainState::Ints(const std::string& name, long long n) const {
  return Find(ints, name, n, model);
}
double TrainState::Double(const std::string& name) const { return Find(doubles, name, 1, model)[0]; }

void WriteTrainState(const std::string& path, const TrainState& state) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw FormatError(path, "file", "cannot write");
    out.write(kMagic, sizeof kMagic);
    Put(out, kVersion);
    Put(out, static_cast<uint32_t>(1 + state.floats.size() + state.ints.size() + state.doubles.size()));
    const std::vector<int64_t> model(state.model.begin(), state.model.end());
    PutEntry(out, kInt64, "model", model);
    for (const auto& [name, values] : state.floats) PutEntry(out, kFloat32, name, values);
    for (const auto& [name, values] : state.ints) PutEntry(out, kInt64, name, values);
    for (const auto& [name, values] : state.doubles) PutEntry(out, kFloat64, name, values);
    if (!out) throw FormatError(path, "file", "write failed");
  }
  std::filesystem::rename(tmp, path);
}

TrainState ReadTrainState(const std::string& path) {
  Reader in(path);
  char magic[8];
  in.Bytes(magic, sizeof magic, "magic");
  if (std::memcmp(magic, kMagic, sizeof magic) != 0)
    throw FormatError(path, "magic", "not a training state file (written by ugs-map train --checkpoint-every)");
  const uint32_t version = in.Get<uint32_t>("version");
  if (version != kVersion)
    throw FormatError(path, "version", "unknown version " + std::to_string(version) + " (this build reads 1)");
  const uint32_t entries = in.Get<uint32_t>("entries");
  TrainState state;
  bool has_model = false;
  for (uint32_t e = 0; e < entries; ++e) {
    const std::string field = "entry " + std::to_string(e);
    const uint8_t kind = in.Get<uint8_t>(field.c_str());
    const uint32_t length = in.Get<uint32_t>(field.c_str());
    if (length > 256) throw FormatError(path, field, "name of " + std::to_string(length) + " bytes");
    std::string name(length, '\0');
    in.Bytes(name.data(), length, field);
    if (state.floats.count(name) || state.ints.count(name) || state.doubles.count(name) || (name == "model" && has_model))
      throw FormatError(path, name, "listed twice");
    if (kind == kFloat32) {
      state.floats[name] = in.Values<float>(name);
    } else if (kind == kInt64) {
      std::vector<int64_t> values = in.Values<int64_t>(name);
      if (name == "model") {
        state.model.assign(values.begin(), values.end());
        has_model = true;
      } else {
        state.ints[name] = std::move(values);
      }
    } else if (kind == kFloat64) {
      state.doubles[name] = in.Values<double>(name);
    } else {
      throw FormatError(path, name, "unknown kind " + std::to_string(kind));
    }
  }
  if (!has_model) throw FormatError(path, "model", "missing (which trainer wrote it)");
  if (state.model != "scaffold" && state.model != "3dgs")
    throw FormatError(path, "model", "unknown trainer \"" + state.model + "\"");
  if (in.Position() != in.size()) throw FormatError(path, "file", "bytes after the last entry");
  return state;
}

}  // namespace ugs
