// The uncertainty field: a sparse FloatGrid for point queries, splatted from
// the map's elements, and the UncertaintyField queries into it.
#include <openvdb/tools/Interpolation.h>

#include <algorithm>
#include <cmath>
#include <sstream>

#include "map_file_grids.h"
#include "map_file_voxels.h"

namespace ugs {
namespace map_internal {
namespace {

// Opacity floor of a Gaussian's weight in the field: near-transparent
// Gaussians still define the voxels they alone reach.
constexpr double kMinFieldWeight = 1e-6;

float FieldBackground(const std::vector<float>& uncertainty) {
  return uncertainty.empty() ? 0.0f : *std::max_element(uncertainty.begin(), uncertainty.end());
}

}  // namespace

FieldSamples FieldSamplesOf(const SplatModel& model) {
  FieldSamples samples;
  if (const auto* cloud = std::get_if<GaussianCloud>(&model)) {
    samples.points = cloud->means;
    samples.weights.resize(cloud->size());
    for (std::size_t i = 0; i < cloud->size(); ++i) {
      const double alpha = 1.0 / (1.0 + std::exp(-double{cloud->opacity_logits[i]}));
      samples.weights[i] = static_cast<float>(std::max(alpha, kMinFieldWeight));
    }
    return samples;
  }
  const ScaffoldGsModel& scaffold = std::get<ScaffoldGsModel>(model);
  const std::size_t k = scaffold.config.n_offsets;
  samples.points.resize(3 * scaffold.num_neural_gaussians());
  samples.weights.assign(scaffold.num_neural_gaussians(), 1.0f);
  for (std::size_t a = 0; a < scaffold.num_anchors(); ++a) {
    for (std::size_t j = 0; j < k; ++j) {
      for (int c = 0; c < 3; ++c) {
        samples.points[3 * (a * k + j) + c] =
            scaffold.anchors[3 * a + c] + scaffold.offsets[3 * (a * k + j) + c] * std::exp(scaffold.scalings[6 * a + c]);
      }
    }
  }
  return samples;
}

// Each element splats weight x trilinear weight into the 8 voxels around its
// point (the corners of the trilinear cell it lies in, so a query at any
// point interpolates only voxels it reached); each voxel then holds the
// weighted mean uncertainty. A mean, not a max: near-transparent floaters
// are where the Fisher information is weakest, and a max would let them
// paint over the opaque surface they float near; Eq. 7 weights rendered
// uncertainty by alpha too. A map without uncertainty has an empty field.
vdb::FloatGrid::Ptr BuildFieldGrid(const FieldSamples& samples, const std::vector<float>& uncertainty,
                                   double voxel_size) {
  const auto transform = vdb::math::Transform::createLinearTransform(voxel_size);
  auto weights = vdb::DoubleGrid::create(0.0);
  auto weighted = vdb::DoubleGrid::create(0.0);
  auto weight_access = weights->getAccessor();
  auto weighted_access = weighted->getAccessor();
  for (std::size_t i = 0; i < uncertainty.size(); ++i) {
    const vdb::Vec3d x = transform->worldToIndex(
        vdb::Vec3d(samples.points[3 * i], samples.points[3 * i + 1], samples.points[3 * i + 2]));
    const vdb::Coord base(static_cast<std::int32_t>(std::floor(x[0])), static_cast<std::int32_t>(std::floor(x[1])),
                          static_cast<std::int32_t>(std::floor(x[2])));
    const vdb::Vec3d f = x - base.asVec3d();
    const double w = samples.weights[i];
    for (int corner = 0; corner < 8; ++corner) {
      double t = w;
      vdb::Coord ijk = base;
      for (int a = 0; a < 3; ++a) {
        const bool upper = (corner >> a) & 1;
        t *= upper ? f[a] : 1.0 - f[a];
        ijk[a] += upper;
      }
      if (t <= 0) continue;  // a point on a voxel plane does not reach the far side
      weight_access.setValue(ijk, weight_access.getValue(ijk) + t);
      weighted_access.setValue(ijk, weighted_access.getValue(ijk) + t * uncertainty[i]);
    }
  }
  auto field = vdb::FloatGrid::create(FieldBackground(uncertainty));
  auto field_access = field->getAccessor();
  for (auto it = weights->cbeginValueOn(); it; ++it) {
    field_access.setValue(it.getCoord(), static_cast<float>(weighted_access.getValue(it.getCoord()) / *it));
  }
  field->setTransform(transform);
  field->setName(kFieldGrid);
  field->setGridClass(vdb::GRID_FOG_VOLUME);
  return field;
}

double CheckFieldTransform(const std::string& path, const vdb::FloatGrid& field) {
  const std::string what = Quoted("grid", kFieldGrid);
  const vdb::math::Transform& transform = field.transform();
  const vdb::Vec3d size = transform.voxelSize();
  if (!transform.isLinear() || !transform.hasUniformScale() || !(size[0] > 0) || !std::isfinite(size[0])) {
    throw FormatError(path, what, "needs a linear transform with uniform, positive voxels.");
  }
  return size[0];
}

double CheckField(const std::string& path, const vdb::FloatGrid& field) {
  const std::string what = Quoted("grid", kFieldGrid);
  const double voxel_size = CheckFieldTransform(path, field);
  if (!std::isfinite(field.background())) throw FormatError(path, what, "background is not a finite number.");
  for (auto it = field.cbeginValueOn(); it; ++it) {
    if (!std::isfinite(*it)) {
      std::ostringstream out;
      out << "voxel " << it.getCoord() << " holds " << *it << ", not a finite number.";
      throw FormatError(path, what, out.str());
    }
  }
  return voxel_size;
}

namespace {

// Trilinear lookup at a world point. A point whose index coordinates leave
// the int32 range (or are NaN) lies in no voxel: it reads the background.
template <typename Accessor>
float SampleField(const Accessor& access, const vdb::FloatGrid& grid, const Eigen::Vector3d& point) {
  const vdb::Vec3d x = grid.transform().worldToIndex(vdb::Vec3d(point.x(), point.y(), point.z()));
  for (int a = 0; a < 3; ++a) {
    if (!(std::abs(x[a]) < kMaxIndexCoordinate)) return grid.background();
  }
  return vdb::tools::BoxSampler::sample(access, x);
}

}  // namespace
}  // namespace map_internal

UncertaintyField::UncertaintyField() = default;

UncertaintyField::UncertaintyField(std::shared_ptr<const Grid> grid) : grid_(std::move(grid)) {}

float UncertaintyField::At(const Eigen::Vector3d& point_in_world) const {
  if (!grid_) return 0.0f;
  // An unsafe (unregistered) accessor per call: no shared mutable state, so
  // concurrent queries need no lock.
  return map_internal::SampleField(grid_->grid->getConstUnsafeAccessor(), *grid_->grid, point_in_world);
}

std::vector<float> UncertaintyField::At(const std::vector<Eigen::Vector3d>& points_in_world) const {
  std::vector<float> values(points_in_world.size(), 0.0f);
  if (!grid_) return values;
  const auto access = grid_->grid->getConstUnsafeAccessor();
  for (std::size_t i = 0; i < points_in_world.size(); ++i) {
    values[i] = map_internal::SampleField(access, *grid_->grid, points_in_world[i]);
  }
  return values;
}

double UncertaintyField::voxel_size() const { return grid_ ? grid_->grid->transform().voxelSize()[0] : 0.0; }

std::size_t UncertaintyField::active_voxels() const {
  return grid_ ? static_cast<std::size_t>(grid_->grid->activeVoxelCount()) : 0;
}

float UncertaintyField::background() const { return grid_ ? grid_->grid->background() : 0.0f; }

}  // namespace ugs
