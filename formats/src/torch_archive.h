// PyTorch's zip serialization (torch.save since 1.6, torch.jit.save):
// <archive>/data.pkl is a pickle whose tensors are
//   torch._utils._rebuild_tensor_v2(persistent_id(('storage', torch.FloatStorage, key, location, numel)),
//                                   storage_offset, size, stride, requires_grad, backward_hooks[, metadata])
// and each storage is the raw little-endian entry <archive>/data/<key>. The
// folder name <archive> varies (the file's stem, or "archive"), so entries are
// matched by their path after the first folder. libzip reads the zip (stored
// or deflated entries, CRCs checked). Internal to ugs_formats_scaffold.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "pickle.h"

namespace ugs::torch_archive {

// A tensor as data.pkl describes it; no element has been read yet.
struct TensorRef {
  std::string storage_key;   // entry data/<storage_key>
  std::string storage_type;  // the storage class, e.g. "FloatStorage"
  std::string location;      // "cpu", "cuda:0", ...
  std::int64_t storage_numel = 0;
  std::int64_t storage_offset = 0;
  std::vector<std::int64_t> sizes;
  std::vector<std::int64_t> strides;

  // "[32, 35]"
  std::string ShapeString() const;
  bool HasShape(const std::vector<std::int64_t>& shape) const { return sizes == shape; }
};

// "[32, 35]" for any shape.
std::string ShapeString(const std::vector<std::int64_t>& shape);

// Interprets v as a _rebuild_tensor_v2 call (or a _rebuild_parameter wrapping
// one). Throws FormatError(file, field, ...) for anything else, for a
// persistent id that is not a storage, or for negative sizes, strides or offset.
TensorRef ParseTensor(const pickle::Value& v, const std::string& file, const std::string& field);

class Archive {
 public:
  // Opens the zip and parses its data.pkl. Throws FormatError(path, ...) when
  // the file is missing, not a zip (a legacy pre-1.6 torch.save pickle is
  // named as such), truncated or corrupt, or has no or several data.pkl.
  explicit Archive(const std::string& path);
  ~Archive();
  Archive(const Archive&) = delete;
  Archive& operator=(const Archive&) = delete;

  const std::string& path() const { return path_; }
  const pickle::Value& root() const { return pickle_.root(); }

  // The tensor's elements in row-major order of its sizes, honouring offset
  // and strides. Call it only once the shape has been checked: the result is
  // sized by it. Throws FormatError(path, field, ...) when the dtype is not
  // float32, the storage entry is missing or not numel * 4 bytes, an element
  // lies outside the storage, or a value is NaN or infinite.
  std::vector<float> ReadFloats(const TensorRef& tensor, const std::string& field) const;

 private:
  struct Zip;
  std::string ReadEntry(const std::string& suffix, const std::string& field) const;

  std::string path_;
  std::unique_ptr<Zip> zip_;
  pickle::Document pickle_;
};

}  // namespace ugs::torch_archive
