// Building and walking OpenVDB point grids with the map file's conventions
// (docs/map-format.md): every attribute NullCodec (bit exact), `index` the
// point's position in the original order, offsets and counts checked before
// anything is read. Shared by the model's point grid (map_file_points.cc)
// and the retrieval views' grid (map_file_retrieval.cc). Internal to
// ugs_formats_map.
#pragma once

#include <openvdb/points/PointAttribute.h>

#include <algorithm>
#include <memory>
#include <string>
#include <vector>

#include "map_file_grids.h"

namespace ugs::map_internal {

// ---- writing: views of the arrays as OpenVDB point attribute lists (the
// interface of points::PointAttributeVector), without copies.

struct PositionList {
  using PosType = vdb::Vec3f;
  using value_type = vdb::Vec3f;
  const std::vector<float>& xyz;
  std::size_t size() const { return xyz.size() / 3; }
  void getPos(std::size_t n, vdb::Vec3f& p) const { p = vdb::Vec3f(xyz[3 * n], xyz[3 * n + 1], xyz[3 * n + 2]); }
};

// Vec3f number n is values[n * pitch + first + 0..2].
struct Vec3List {
  using value_type = vdb::Vec3f;
  const float* values;
  std::size_t pitch;
  std::size_t first;
  void get(vdb::Vec3f& v, std::size_t n) const {
    const float* p = values + n * pitch + first;
    v = vdb::Vec3f(p[0], p[1], p[2]);
  }
  void get(vdb::Vec3f& v, std::size_t n, vdb::Index) const { get(v, n); }
};

// Element m of point n is values[n * stride + m], of any attribute type.
template <typename T>
struct ValueList {
  using value_type = T;
  const T* values;
  std::size_t stride;
  void get(T& v, std::size_t n) const { v = values[n * stride]; }
  void get(T& v, std::size_t n, vdb::Index m) const { v = values[n * stride + m]; }
};

using FloatList = ValueList<float>;

// Point n's value is n: its original index.
struct IndexList {
  using value_type = std::int32_t;
  void get(std::int32_t& v, std::size_t n) const { v = static_cast<std::int32_t>(n); }
  void get(std::int32_t& v, std::size_t n, vdb::Index) const { get(v, n); }
};

class GridBuilder {
 public:
  GridBuilder(const std::vector<float>& positions, double voxel_size, const char* name)
      : transform_(vdb::math::Transform::createLinearTransform(voxel_size)),
        index_grid_(vdb::tools::createPointIndexGrid<vdb::tools::PointIndexGrid>(PositionList{positions},
                                                                                  *transform_)),
        // NullCodec keeps positions (and every attribute below) bit exact.
        grid_(vdbp::createPointDataGrid<vdbp::NullCodec, vdbp::PointDataGrid>(*index_grid_, PositionList{positions},
                                                                              *transform_)) {
    grid_->setName(name);
    Add<std::int32_t>(kIndexAttribute, IndexList{});
  }

  template <typename T, typename List, typename Codec = vdbp::NullCodec>
  void Add(const std::string& name, const List& list, vdb::Index stride = 1) {
    vdbp::appendAttribute<T, Codec>(grid_->tree(), name, T(0), stride);
    vdbp::populateAttribute(grid_->tree(), index_grid_->tree(), name, list, stride, /*insertMetadata=*/false);
  }
  void AddFloats(const std::string& name, const std::vector<float>& values, std::size_t stride) {
    Add<float>(name, FloatList{values.data(), stride}, static_cast<vdb::Index>(stride));
  }
  template <typename T, typename Codec = vdbp::NullCodec>
  void AddValues(const std::string& name, const std::vector<T>& values, std::size_t stride) {
    Add<T, ValueList<T>, Codec>(name, ValueList<T>{values.data(), stride}, static_cast<vdb::Index>(stride));
  }
  void AddPerElement(const UncertaintyMap& map, std::size_t stride) {
    if (!map.uncertainty.empty()) AddFloats(kUncertaintyAttribute, map.uncertainty, stride);
    if (!map.information.empty()) AddFloats(kInformationAttribute, map.information, stride);
  }

  vdbp::PointDataGrid::Ptr grid() const { return grid_; }

 private:
  vdb::math::Transform::Ptr transform_;
  vdb::tools::PointIndexGrid::Ptr index_grid_;
  vdbp::PointDataGrid::Ptr grid_;
};


// ---- reading

// Read handle on one attribute of a leaf, checked for value type and stride.
template <typename T>
std::unique_ptr<vdbp::AttributeHandle<T>> RequireAttribute(const std::string& path,
                                                           const vdbp::PointDataTree::LeafNodeType& leaf,
                                                           const std::string& name, vdb::Index stride = 1) {
  const std::size_t position = leaf.attributeSet().find(name);
  if (position == vdbp::AttributeSet::INVALID_POS) throw FormatError(path, Quoted("attribute", name), "missing.");
  const vdbp::AttributeArray& array = leaf.constAttributeArray(position);
  if (!array.hasValueType<T>() || array.stride() != stride || !array.hasConstantStride()) {
    throw FormatError(path, Quoted("attribute", name),
                      "has type " + array.type().first + " with stride " + std::to_string(array.stride()) +
                          ", expected " + vdb::typeNameAsString<T>() + " with stride " + std::to_string(stride) +
                          ".");
  }
  return std::make_unique<vdbp::AttributeHandle<T>>(array);
}

using FloatHandle = std::unique_ptr<vdbp::AttributeHandle<float>>;
using Vec3Handle = std::unique_ptr<vdbp::AttributeHandle<vdb::Vec3f>>;

// A float attribute copied into values[index * stride + m].
// The writer stores every attribute with NullCodec; such an array that is
// not uniform (collapsed to one value) is read straight from its buffer: a
// handle's get() is an indirect call per value, which dominated the load of
// wide attributes (a Scaffold-GS anchor has 76 floats).
inline const float* RawFloats(const vdbp::AttributeArray& array) {
  using Raw = vdbp::TypedAttributeArray<float, vdbp::NullCodec>;
  if (!array.isType<Raw>() || array.isUniform()) return nullptr;
  return static_cast<const Raw&>(array).constData();
}

struct FloatField {
  FloatHandle handle;
  std::vector<float>* values;
  std::size_t stride;
  const float* raw = nullptr;  // the buffer, where RawFloats gives one
  void Copy(vdb::Index p, std::size_t index) const {
    float* out = values->data() + index * stride;
    if (raw) {
      std::copy_n(raw + std::size_t(p) * stride, stride, out);
      return;
    }
    for (std::size_t m = 0; m < stride; ++m) out[m] = handle->get(p, static_cast<vdb::Index>(m));
  }
};

// A float attribute of a leaf, checked for type and stride, copied into values.
inline FloatField OpenFloatField(const std::string& path, const vdbp::PointDataTree::LeafNodeType& leaf,
                          const std::string& name, std::vector<float>* values, std::size_t stride) {
  FloatField field{RequireAttribute<float>(path, leaf, name, static_cast<vdb::Index>(stride)), values, stride};
  field.raw = RawFloats(leaf.constAttributeArray(leaf.attributeSet().find(name)));
  return field;
}

// Walks every point of a point grid: checks offsets and the count, and hands
// each point's (leaf, position, world position, original index) to a
// per-kind reader that copies its attributes.
class PointGridWalker {
 public:
  PointGridWalker(const std::string& path, const char* grid_name, std::size_t n)
      : path_(path), grid_name_(grid_name), n_(n), seen_(n, 0) {}

  template <typename PerLeaf>
  void Walk(const vdbp::PointDataGrid& grid, PerLeaf&& per_leaf) {
    // Offsets and counts first: every read below then stays inside its leaf.
    std::size_t total = 0;
    for (auto leaf = grid.tree().cbeginLeaf(); leaf; ++leaf) {
      leaf->validateOffsets();
      total += leaf->pointCount();
    }
    if (total != n_) {
      throw FormatError(path_, Quoted("grid", grid_name_),
                        "holds " + std::to_string(total) + " points but the metadata says " + std::to_string(n_) + ".");
    }
    for (auto leaf = grid.tree().cbeginLeaf(); leaf; ++leaf) {
      const auto index = RequireAttribute<std::int32_t>(path_, *leaf, kIndexAttribute);
      const auto position = RequireAttribute<vdb::Vec3f>(path_, *leaf, kPositionAttribute);
      auto copy = per_leaf(*leaf);
      vdb::Index begin = 0;
      for (vdb::Index voxel = 0; voxel < vdbp::PointDataTree::LeafNodeType::SIZE; ++voxel) {
        const vdb::Index end = leaf->getValue(voxel);
        const vdb::Vec3d centre = leaf->offsetToGlobalCoord(voxel).asVec3d();
        for (vdb::Index p = begin; p < end; ++p) {
          const std::size_t i = TakeIndex(index->get(p));
          const vdb::Vec3d world = grid.transform().indexToWorld(centre + vdb::Vec3d(position->get(p)));
          copy(p, i, world);
        }
        begin = end;
      }
    }
  }

 private:
  std::size_t TakeIndex(std::int32_t index) {
    if (index < 0 || static_cast<std::size_t>(index) >= n_) {
      throw FormatError(path_, Quoted("attribute", kIndexAttribute),
                        std::to_string(index) + " is outside 0.." + std::to_string(n_ - 1) + ".");
    }
    if (seen_[index]) {
      throw FormatError(path_, Quoted("attribute", kIndexAttribute),
                        "point " + std::to_string(index) + " appears twice.");
    }
    seen_[index] = 1;
    return static_cast<std::size_t>(index);
  }

  const std::string& path_;
  const char* grid_name_;
  std::size_t n_;
  std::vector<std::uint8_t> seen_;
};


}  // namespace ugs::map_internal
