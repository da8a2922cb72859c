// The point grids: one point per Gaussian ("gaussians") or per anchor
// ("anchors"), every raw parameter an attribute (NullCodec: bit exact), and
// `index` the element's position in the original order (OpenVDB orders
// points by voxel).
#include <openvdb/points/PointAttribute.h>
#include <openvdb/points/PointCount.h>

#include <algorithm>
#include <cmath>
#include <sstream>

#include "map_file_grids.h"

namespace ugs::map_internal {
namespace {

constexpr char kLogScaleAttribute[] = "log_scale";
constexpr char kRotationAttribute[] = "rotation";
constexpr char kOpacityAttribute[] = "opacity_logit";
constexpr char kOffsetAttribute[] = "offset";
constexpr char kFeatureAttribute[] = "feature";
constexpr char kScalingAttribute[] = "scaling";
constexpr vdb::Index kRotationStride = 4;

std::string ShAttribute(int k) { return "sh_" + std::to_string(k); }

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

// Element m of point n is values[n * stride + m].
struct FloatList {
  using value_type = float;
  const float* values;
  std::size_t stride;
  void get(float& v, std::size_t n) const { v = values[n * stride]; }
  void get(float& v, std::size_t n, vdb::Index m) const { v = values[n * stride + m]; }
};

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

  template <typename T, typename List>
  void Add(const std::string& name, const List& list, vdb::Index stride = 1) {
    vdbp::appendAttribute<T, vdbp::NullCodec>(grid_->tree(), name, T(0), stride);
    vdbp::populateAttribute(grid_->tree(), index_grid_->tree(), name, list, stride, /*insertMetadata=*/false);
  }
  void AddFloats(const std::string& name, const std::vector<float>& values, std::size_t stride) {
    Add<float>(name, FloatList{values.data(), stride}, static_cast<vdb::Index>(stride));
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

vdbp::PointDataGrid::Ptr BuildGaussianGrid(const UncertaintyMap& map, const GaussianCloud& cloud, double voxel) {
  GridBuilder b(cloud.means, voxel, kGaussiansGrid);
  b.Add<vdb::Vec3f>(kLogScaleAttribute, Vec3List{cloud.log_scales.data(), 3, 0});
  b.AddFloats(kRotationAttribute, cloud.rotations, kRotationStride);
  b.AddFloats(kOpacityAttribute, cloud.opacity_logits, 1);
  const int k_count = cloud.num_sh_coefficients();
  for (int k = 0; k < k_count; ++k) {
    b.Add<vdb::Vec3f>(ShAttribute(k), Vec3List{cloud.sh.data(), static_cast<std::size_t>(3 * k_count),
                                               static_cast<std::size_t>(3 * k)});
  }
  b.AddPerElement(map, 1);
  return b.grid();
}

vdbp::PointDataGrid::Ptr BuildAnchorGrid(const UncertaintyMap& map, const ScaffoldGsModel& model, double voxel) {
  const std::size_t k = model.config.n_offsets;
  GridBuilder b(model.anchors, voxel, kAnchorsGrid);
  b.AddFloats(kOffsetAttribute, model.offsets, 3 * k);
  b.AddFloats(kFeatureAttribute, model.features, model.config.feat_dim);
  b.AddFloats(kScalingAttribute, model.scalings, 6);
  b.AddFloats(kRotationAttribute, model.rotations, kRotationStride);
  b.AddFloats(kOpacityAttribute, model.opacity_logits, 1);
  b.AddPerElement(map, k);
  return b.grid();
}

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
const float* RawFloats(const vdbp::AttributeArray& array) {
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
FloatField OpenFloatField(const std::string& path, const vdbp::PointDataTree::LeafNodeType& leaf,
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

// uncertainty (required or absent as the metadata says) and information
// (optional, but all or nothing), stride values per point.
class PerElementFields {
 public:
  PerElementFields(const std::string& path, const GridShape& shape, std::size_t stride, UncertaintyMap* map)
      : path_(path), shape_(shape), stride_(stride), map_(map) {
    if (shape.has_uncertainty) map_->uncertainty.assign(shape.num_points * stride, 0.0f);
  }

  // The leaf's handles, in order: uncertainty (if baked), information (if stored).
  std::vector<FloatField> Open(const vdbp::PointDataTree::LeafNodeType& leaf) {
    std::vector<FloatField> fields;
    const bool has_uncertainty = leaf.attributeSet().find(kUncertaintyAttribute) != vdbp::AttributeSet::INVALID_POS;
    if (shape_.has_uncertainty || has_uncertainty) {
      if (!shape_.has_uncertainty)
        throw FormatError(path_, Quoted("attribute", kUncertaintyAttribute),
                          "present, but the metadata says the map has no uncertainty.");
      fields.push_back(Field(leaf, kUncertaintyAttribute, &map_->uncertainty));
    }
    const bool present = leaf.attributeSet().find(kInformationAttribute) != vdbp::AttributeSet::INVALID_POS;
    if (first_leaf_) {
      if (present) map_->information.assign(shape_.num_points * stride_, 0.0f);
    } else if (present != !map_->information.empty()) {
      throw FormatError(path_, Quoted("attribute", kInformationAttribute), "present in some leaves of the grid only.");
    }
    first_leaf_ = false;
    if (present) fields.push_back(Field(leaf, kInformationAttribute, &map_->information));
    return fields;
  }

 private:
  FloatField Field(const vdbp::PointDataTree::LeafNodeType& leaf, const char* name, std::vector<float>* values) {
    return OpenFloatField(path_, leaf, name, values, stride_);
  }

  const std::string& path_;
  const GridShape& shape_;
  std::size_t stride_;
  UncertaintyMap* map_;
  bool first_leaf_ = true;
};

void ReadGaussianGrid(const std::string& path, const vdbp::PointDataGrid& grid, const GridShape& shape,
                      UncertaintyMap* map) {
  GaussianCloud& cloud = std::get<GaussianCloud>(map->model);
  cloud.sh_degree = shape.sh_degree;
  cloud.resize(shape.num_points);
  const int k_count = cloud.num_sh_coefficients();
  PerElementFields per_element(path, shape, 1, map);
  PointGridWalker(path, kGaussiansGrid, shape.num_points).Walk(grid, [&](const auto& leaf) {
    Vec3Handle log_scale = RequireAttribute<vdb::Vec3f>(path, leaf, kLogScaleAttribute);
    std::vector<FloatField> fields;
    fields.push_back(OpenFloatField(path, leaf, kRotationAttribute, &cloud.rotations, kRotationStride));
    fields.push_back(OpenFloatField(path, leaf, kOpacityAttribute, &cloud.opacity_logits, 1));
    std::vector<Vec3Handle> sh;
    for (int k = 0; k < k_count; ++k) sh.push_back(RequireAttribute<vdb::Vec3f>(path, leaf, ShAttribute(k)));
    for (FloatField& f : per_element.Open(leaf)) fields.push_back(std::move(f));
    return [&cloud, k_count, log_scale = std::move(log_scale), fields = std::move(fields), sh = std::move(sh)](
               vdb::Index p, std::size_t i, const vdb::Vec3d& world) {
      const vdb::Vec3f s = log_scale->get(p);
      for (int c = 0; c < 3; ++c) {
        cloud.means[3 * i + c] = static_cast<float>(world[c]);
        cloud.log_scales[3 * i + c] = s[c];
      }
      for (const FloatField& f : fields) f.Copy(p, i);
      for (int k = 0; k < k_count; ++k) {
        const vdb::Vec3f v = sh[k]->get(p);
        for (int c = 0; c < 3; ++c) cloud.sh[(i * k_count + k) * 3 + c] = v[c];
      }
    };
  });
}

void ReadAnchorGrid(const std::string& path, const vdbp::PointDataGrid& grid, const GridShape& shape,
                    UncertaintyMap* map) {
  ScaffoldGsModel& model = std::get<ScaffoldGsModel>(map->model);
  const std::size_t n = shape.num_points, k = model.config.n_offsets, f = model.config.feat_dim;
  model.anchors.assign(3 * n, 0.0f);
  model.offsets.assign(3 * k * n, 0.0f);
  model.features.assign(f * n, 0.0f);
  model.scalings.assign(6 * n, 0.0f);
  model.rotations.assign(4 * n, 0.0f);
  model.opacity_logits.assign(n, 0.0f);
  PerElementFields per_element(path, shape, k, map);
  PointGridWalker(path, kAnchorsGrid, n).Walk(grid, [&](const auto& leaf) {
    std::vector<FloatField> fields;
    const auto add = [&](const char* name, std::vector<float>* values, std::size_t stride) {
      fields.push_back(OpenFloatField(path, leaf, name, values, stride));
    };
    add(kOffsetAttribute, &model.offsets, 3 * k);
    add(kFeatureAttribute, &model.features, f);
    add(kScalingAttribute, &model.scalings, 6);
    add(kRotationAttribute, &model.rotations, kRotationStride);
    add(kOpacityAttribute, &model.opacity_logits, 1);
    for (FloatField& field : per_element.Open(leaf)) fields.push_back(std::move(field));
    return [&model, fields = std::move(fields)](vdb::Index p, std::size_t i, const vdb::Vec3d& world) {
      for (int c = 0; c < 3; ++c) model.anchors[3 * i + c] = static_cast<float>(world[c]);
      for (const FloatField& field : fields) field.Copy(p, i);
    };
  });
}

}  // namespace

const char* PointGridName(SplatModelKind kind) {
  return kind == SplatModelKind::kScaffoldGs ? kAnchorsGrid : kGaussiansGrid;
}

vdbp::PointDataGrid::Ptr BuildPointGrid(const UncertaintyMap& map, double voxel_size) {
  if (const auto* scaffold = std::get_if<ScaffoldGsModel>(&map.model)) return BuildAnchorGrid(map, *scaffold, voxel_size);
  return BuildGaussianGrid(map, std::get<GaussianCloud>(map.model), voxel_size);
}

// The grid's own point count (its leaves' offsets validated) must be the
// metadata's before anything is sized by the metadata: a crafted file could
// otherwise claim 2^31 points over a grid of three and have the readers
// allocate hundreds of GB.
void CheckPointCount(const std::string& path, const vdbp::PointDataGrid& grid, const GridShape& shape) {
  std::size_t total = 0;
  for (auto leaf = grid.tree().cbeginLeaf(); leaf; ++leaf) {
    leaf->validateOffsets();
    total += leaf->pointCount();
  }
  if (total != shape.num_points) {
    throw FormatError(path, Quoted("grid", grid.getName()),
                      "holds " + std::to_string(total) + " points but the metadata says " +
                          std::to_string(shape.num_points) + ".");
  }
}

void ReadPointGrid(const std::string& path, const vdbp::PointDataGrid& grid, const GridShape& shape,
                   UncertaintyMap* map) {
  CheckPointCount(path, grid, shape);
  if (std::holds_alternative<ScaffoldGsModel>(map->model)) return ReadAnchorGrid(path, grid, shape, map);
  ReadGaussianGrid(path, grid, shape, map);
}

}  // namespace ugs::map_internal
