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
#include "map_file_point_grid.h"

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
